"""Success metrics: symmetric Chamfer distance between surfaces (deformables) and pose error (rigid)."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# barycentric sample pattern per triangle: centroid + three points towards the corners
_BARY = np.array([[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])


def surface_samples(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Points on a triangle mesh: the vertices plus four fixed barycentric samples per face -> [V + 4F, 3].

    The pattern is fixed, so the same material points are sampled in every configuration.
    """
    tri = vertices[faces]  # [F, 3, 3]
    inner = np.einsum("sk,fkd->fsd", _BARY, tri).reshape(-1, 3)  # [4F, 3]
    return np.concatenate([vertices, inner])


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Chamfer distance (metres): the mean of the two mean nearest-neighbour distances.

    Args:
        a: ``[N, 3]`` points.
        b: ``[M, 3]`` points.
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != 3 or b.shape[1] != 3 or not len(a) or not len(b):
        raise ValueError(f"chamfer expects two non-empty [N, 3] point sets, got {a.shape} and {b.shape}")
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    return float(0.5 * (d_ab.mean() + d_ba.mean()))


def mesh_chamfer(v_a: np.ndarray, v_b: np.ndarray, faces: np.ndarray) -> float:
    """Chamfer distance between two configurations ``[V, 3]`` of the same mesh (faces ``[F, 3]``)."""
    return chamfer(surface_samples(v_a, faces), surface_samples(v_b, faces))


def mean_point_error(v_a: np.ndarray, v_b: np.ndarray) -> float:
    """Mean distance between corresponding points ``[V, 3]`` (uses the simulator's correspondence)."""
    return float(np.linalg.norm(np.asarray(v_a) - np.asarray(v_b), axis=1).mean())
