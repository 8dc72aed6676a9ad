"""Turn 2D correspondences plus depth into matched 3D points (camera frame, metres).

Depth maps are z-depth (distance along the optical axis, metres) ``[H, W]`` with 0 (or a
non-finite value) where there is no measurement. Pixels follow :mod:`doduo.conventions` (x = column,
pixel centres at integers); a sub-pixel target point takes the depth of its nearest pixel (no
interpolation across depth edges).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..camera import backproject, check_intrinsics


@dataclass
class LiftedPairs:
    """Correspondences that survived lifting.

    Attributes:
        src_pixels: ``[M, 2]`` source pixels (x, y).
        dst_pixels: ``[M, 2]`` predicted target pixels (x, y).
        p_src: ``[M, 3]`` source camera-frame points.
        p_dst: ``[M, 3]`` target camera-frame points.
        index: ``[M]`` indices into the correspondences given to :func:`lift_correspondences`.
    """

    src_pixels: np.ndarray
    dst_pixels: np.ndarray
    p_src: np.ndarray
    p_dst: np.ndarray
    index: np.ndarray

    def __len__(self) -> int:
        return len(self.index)


def check_depth(depth: np.ndarray, name: str = "depth") -> np.ndarray:
    """Validate a depth map ``[H, W]`` -> float64 with invalid entries (<= 0 or non-finite) set to 0."""
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"{name} must be a [H, W] z-depth map in metres, got shape {d.shape}")
    return np.where(np.isfinite(d) & (d > 0), d, 0.0)


def lookup_depth(depth: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Depth of the nearest pixel for points ``[N, 2]`` (x, y) -> ``[N]`` (0 outside the image)."""
    h, w = depth.shape
    p = np.asarray(pixels, dtype=np.float64)
    ok = np.isfinite(p).all(1)
    col = np.rint(np.where(ok, p[:, 0], -1)).astype(np.int64)
    row = np.rint(np.where(ok, p[:, 1], -1)).astype(np.int64)
    inside = ok & (col >= 0) & (col < w) & (row >= 0) & (row < h)
    z = np.zeros(len(p))
    z[inside] = depth[row[inside], col[inside]]
    return z


def grid_pixels(shape: Sequence[int], mask: Optional[np.ndarray] = None, stride: int = 1) -> np.ndarray:
    """Integer pixels ``[N, 2]`` (x, y) on a ``stride`` grid of an image ``(H, W)``, inside ``mask`` if given."""
    h, w = int(shape[0]), int(shape[1])
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    ys, xs = np.mgrid[0:h:stride, 0:w:stride]
    pix = np.stack([xs.ravel(), ys.ravel()], 1)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != (h, w):
            raise ValueError(f"mask must be [H, W] = [{h}, {w}], got {m.shape}")
        pix = pix[m[pix[:, 1], pix[:, 0]]]
    return pix.astype(np.float64)


def flow_targets(flow: np.ndarray, src_pixels: np.ndarray) -> np.ndarray:
    """Target pixels ``src + flow(src)`` for integer source pixels ``[N, 2]``; ``flow`` is ``[2, H, W]``."""
    f = np.asarray(flow, dtype=np.float64)
    if f.ndim == 4 and f.shape[0] == 1:
        f = f[0]
    if f.ndim != 3 or f.shape[0] != 2:
        raise ValueError(f"flow must be [2, H, W] (or [1, 2, H, W]), got shape {f.shape}")
    ij = src_pixels.astype(np.int64)
    return src_pixels + f[:, ij[:, 1], ij[:, 0]].T


def lift_correspondences(
    src_pixels: np.ndarray,
    dst_pixels: np.ndarray,
    src_depth: np.ndarray,
    dst_depth: np.ndarray,
    intrinsics: Sequence[float],
    dst_intrinsics: Optional[Sequence[float]] = None,
) -> LiftedPairs:
    """Back-project matched pixels with their depth; pairs with invalid depth on either side are dropped.

    Args:
        src_pixels, dst_pixels: ``[N, 2]`` (x, y) pixels in the source / target image.
        src_depth, dst_depth: ``[H, W]`` z-depth maps in metres (0 = invalid).
        intrinsics: ``(fx, fy, cx, cy)`` of the source camera (and the target one unless
            ``dst_intrinsics`` is given).

    Returns:
        :class:`LiftedPairs` with the M <= N valid pairs.
    """
    k_src = check_intrinsics(intrinsics)
    k_dst = check_intrinsics(dst_intrinsics) if dst_intrinsics is not None else k_src
    sp, dp = np.asarray(src_pixels, dtype=np.float64), np.asarray(dst_pixels, dtype=np.float64)
    if sp.ndim != 2 or sp.shape[1] != 2 or sp.shape != dp.shape:
        raise ValueError(f"pixels must be matched [N, 2] arrays, got {sp.shape} and {dp.shape}")
    zs = lookup_depth(check_depth(src_depth, "src_depth"), sp)
    zd = lookup_depth(check_depth(dst_depth, "dst_depth"), dp)
    idx = np.nonzero((zs > 0) & (zd > 0))[0]
    return LiftedPairs(
        sp[idx], dp[idx], backproject(sp[idx], zs[idx], k_src), backproject(dp[idx], zd[idx], k_dst), idx
    )
