"""The oracle's flow: where each visible surface point of the object is in the goal state, in pixels.

Each object pixel is lifted with the rendered depth to a world point, which is attached to the
nearest triangle of the object's surface mesh in the current state (barycentric coordinates of
its projection onto that triangle). The same combination of the goal state's vertices, projected
into the camera, is the pixel's goal position. The engine's exact vertex (or body) positions give
the meshes; occlusion in the goal is ignored (the flow says where the material went, visible or not).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..camera import backproject, invert, project, transform
from .world import Observation


def surface_coordinates(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, k: int = 8) -> tuple:
    """Attach points to the nearest of the ``k`` triangles with the closest centroids.

    Args:
        points: ``[N, 3]`` world points near the surface.
        vertices: ``[V, 3]`` mesh vertices.
        faces: ``[F, 3]`` triangles.
        k: candidate triangles per point.

    Returns:
        ``(face [N] int, bary [N, 3], distance [N])``: the triangle, the barycentric coordinates of the
        point's projection onto it (clipped to the triangle) and the distance to that projection.
    """
    tri = vertices[faces]  # [F, 3, 3]
    k = min(k, len(faces))
    _, cand = cKDTree(tri.mean(1)).query(points, k=k)  # [N, k]
    cand = cand.reshape(len(points), k)
    a, b, c = tri[cand, 0], tri[cand, 1], tri[cand, 2]  # [N, k, 3] each
    e0, e1, r = b - a, c - a, points[:, None] - a
    d00, d01, d11 = (e0 * e0).sum(-1), (e0 * e1).sum(-1), (e1 * e1).sum(-1)
    d20, d21 = (r * e0).sum(-1), (r * e1).sum(-1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-18)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    bary = np.clip(np.stack([1.0 - v - w, v, w], -1), 0.0, None)  # [N, k, 3]
    bary /= np.maximum(bary.sum(-1, keepdims=True), 1e-12)
    proj = bary[..., 0:1] * a + bary[..., 1:2] * b + bary[..., 2:3] * c
    dist = np.linalg.norm(points[:, None] - proj, axis=-1)  # [N, k]
    best = np.argmin(dist, 1)
    rows = np.arange(len(points))
    return cand[rows, best], bary[rows, best], dist[rows, best]


def pixel_points(obs: Observation, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points ``[N, 3]`` of the pixels in ``mask`` with depth, and their (xs, ys)."""
    ys, xs = np.nonzero(mask & (obs.depth > 0))
    cam = backproject(np.stack([xs, ys], 1).astype(np.float64), obs.depth[ys, xs].astype(np.float64), obs.intrinsics)
    return transform(cam, obs.cam_to_world), xs, ys


def true_flow(obs: Observation, vertices_now: np.ndarray, vertices_goal: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Ground-truth flow ``[H, W, 2]`` (x, y, pixels) of the object pixels of ``obs`` to the goal; 0 elsewhere.

    Args:
        obs: the current observation (its depth, mask and camera).
        vertices_now: ``[V, 3]`` object mesh vertices in the observed state (world frame).
        vertices_goal: ``[V, 3]`` the same vertices in the goal state.
        faces: ``[F, 3]`` the surface triangles.
    """
    h, w = obs.depth.shape
    flow = np.zeros((h, w, 2), np.float32)
    pts, xs, ys = pixel_points(obs, obs.mask)
    if len(pts) == 0:
        return flow
    face, bary, _ = surface_coordinates(pts, np.asarray(vertices_now, np.float64), faces)
    goal = (bary[..., None] * np.asarray(vertices_goal, np.float64)[faces[face]]).sum(1)  # [N, 3]
    px = project(transform(goal, invert(obs.cam_to_world)), obs.intrinsics)  # [N, 2]
    flow[ys, xs] = (px - np.stack([xs, ys], 1)).astype(np.float32)
    return flow
