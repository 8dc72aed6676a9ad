"""Drawing an estimated (and optionally the true) joint over an image."""
from __future__ import annotations

from typing import Optional, Sequence

import cv2
import numpy as np

from ..camera import project
from .joints import Joint

RED, GREEN = (230, 40, 40), (40, 200, 60)  # estimate, ground truth (as in the paper's figure)


def _segment(joint: Joint, points: Optional[np.ndarray], length: float) -> np.ndarray:
    """Two 3D end points ``[2, 3]`` of the axis segment to draw."""
    if joint.type == "prismatic":
        start = joint.pivot
        return np.stack([start, start + joint.axis * max(joint.state, 0.05)])
    if points is not None and len(points):
        s = (points - joint.pivot) @ joint.axis
        lo, hi = np.percentile(s, [2, 98])
        pad = 0.15 * max(hi - lo, 1e-3)
        return joint.pivot + np.outer([lo - pad, hi + pad], joint.axis)
    return joint.pivot + np.outer([-length / 2, length / 2], joint.axis)


def draw_joint(image: np.ndarray, joint: Joint, intrinsics: Sequence[float], points: Optional[np.ndarray] = None,
               gt: Optional[Joint] = None, length: float = 0.5, thickness: int = 2) -> np.ndarray:
    """Draw the joint axis (red; the true one in green) over an RGB image ``[H, W, 3]`` uint8.

    Revolute: the axis line over the extent of ``points`` ([N, 3] moving-part points, source camera
    frame) along it, else ``length`` metres around the pivot. Prismatic: an arrow from the pivot
    along the direction, as long as the displacement (at least 5 cm). Static joints draw nothing.

    Returns:
        A new ``[H, W, 3]`` uint8 image.
    """
    out = np.ascontiguousarray(np.asarray(image, dtype=np.uint8).copy())
    for j, colour in ((gt, GREEN), (joint, RED)):
        if j is None or j.type == "static":
            continue
        seg = _segment(j, points, length)
        if (seg[:, 2] <= 1e-3).any():
            continue  # behind the camera
        a, b = np.clip(project(seg, intrinsics), -1e4, 1e4)  # cv2 clips the line to the image
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            continue
        pa, pb = tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b)
        if j.type == "prismatic":
            cv2.arrowedLine(out, pa, pb, colour, thickness, cv2.LINE_AA, tipLength=0.2)
        else:
            cv2.line(out, pa, pb, colour, thickness, cv2.LINE_AA)
            c = np.clip(project(j.pivot, intrinsics), -1e4, 1e4)
            cv2.circle(out, tuple(int(round(v)) for v in c), thickness + 2, colour, -1, cv2.LINE_AA)
    return out
