"""Pinhole camera helpers: world -> camera poses, projection and back-projection.

Camera frame: x right, y down, z forward (metres). Pixel coordinates follow
:mod:`doduo.conventions`: (x, y) with x the column, pixel centres at integer coordinates, so the
pixel (0, 0) covers [-0.5, 0.5]^2. Intrinsics are ``(fx, fy, cx, cy)`` in pixels:
``x = fx * X / Z + cx`` and ``y = fy * Y / Z + cy``.
"""
from __future__ import annotations

from typing import Sequence, Tuple

import numpy as np

Intrinsics = Tuple[float, float, float, float]


def check_intrinsics(intrinsics: Sequence[float]) -> Intrinsics:
    """Validate ``(fx, fy, cx, cy)`` and return it as a tuple of floats."""
    k = tuple(float(v) for v in intrinsics)
    if len(k) != 4 or not all(np.isfinite(k)) or k[0] <= 0 or k[1] <= 0:
        raise ValueError(f"intrinsics must be (fx, fy, cx, cy) with fx, fy > 0, got {intrinsics}")
    return k  # type: ignore[return-value]


def intrinsics_from_fov(fov_deg: float, size: Sequence[int]) -> Intrinsics:
    """Square-pixel intrinsics with horizontal field of view ``fov_deg`` for an image ``size=(H, W)``.

    The principal point is the image centre ``((W - 1) / 2, (H - 1) / 2)`` (pixel centres at integers).
    """
    h, w = int(size[0]), int(size[1])
    if not 0 < fov_deg < 180:
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg}")
    f = 0.5 * w / np.tan(np.radians(fov_deg) / 2)
    return (f, f, (w - 1) / 2.0, (h - 1) / 2.0)


def look_at(eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """World -> camera transform of a camera at ``eye`` looking at ``target``.

    Args:
        eye: camera centre [3] in world coordinates.
        target: a world point [3] that projects to the principal point.
        up: world direction [3] that appears upward (negative image y) in the image.

    Returns:
        ``[4, 4]`` float64 matrix ``T`` with ``p_cam = T[:3, :3] @ p_world + T[:3, 3]``.
    """
    eye, target, up = (np.asarray(v, dtype=np.float64).reshape(3) for v in (eye, target, up))
    z = target - eye
    if np.linalg.norm(z) < 1e-12:
        raise ValueError("look_at: eye and target coincide; pass distinct points")
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to `up`; pass another up vector")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.stack([x, y, z], 0)  # [3, 3] rows = camera axes in world coordinates
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = -rot @ eye
    return t


def transform(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Apply a rigid/affine ``[4, 4]`` transform to points ``[..., 3]`` -> ``[..., 3]``."""
    points = np.asarray(points, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    if points.shape[-1] != 3 or T.shape != (4, 4):
        raise ValueError(f"transform expects points [..., 3] and T [4, 4], got {points.shape} and {T.shape}")
    return points @ T[:3, :3].T + T[:3, 3]


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid ``[4, 4]`` transform."""
    T = np.asarray(T, dtype=np.float64)
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def project(points_cam: np.ndarray, intrinsics: Sequence[float]) -> np.ndarray:
    """Project camera-frame points ``[..., 3]`` to pixels ``[..., 2]`` (x, y).

    Points with ``z <= 0`` give non-finite or meaningless pixels; filter them before use.
    """
    fx, fy, cx, cy = check_intrinsics(intrinsics)
    p = np.asarray(points_cam, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = fx * p[..., 0] / p[..., 2] + cx
        y = fy * p[..., 1] / p[..., 2] + cy
    return np.stack([x, y], -1)


def backproject(uv_pixels: np.ndarray, depth: np.ndarray, intrinsics: Sequence[float]) -> np.ndarray:
    """Lift pixels ``[..., 2]`` (x, y) with z-depth ``[...]`` (metres along the optical axis) to ``[..., 3]``."""
    fx, fy, cx, cy = check_intrinsics(intrinsics)
    uv = np.asarray(uv_pixels, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float64)
    if uv.shape[-1] != 2 or uv.shape[:-1] != z.shape:
        raise ValueError(f"backproject expects pixels [..., 2] and depth [...], got {uv.shape} and {z.shape}")
    return np.stack([(uv[..., 0] - cx) / fx * z, (uv[..., 1] - cy) / fy * z, z], -1)


def depth_to_points(depth: np.ndarray, intrinsics: Sequence[float]) -> np.ndarray:
    """Back-project every pixel of a depth map ``[H, W]`` -> camera points ``[H, W, 3]`` (0 depth -> origin)."""
    h, w = depth.shape
    ys, xs = np.mgrid[0:h, 0:w]
    return backproject(np.stack([xs, ys], -1), depth, intrinsics)
