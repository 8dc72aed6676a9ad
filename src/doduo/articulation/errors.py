"""Articulation errors as reported in the paper (Table 1, right): Angle, Pos, State, Dist.

* Angle: angle between predicted and true axis directions in degrees, sign-invariant, in [0, 90].
* Pos: distance between the predicted and true axis *lines* (metres); revolute joints only.
* State: |predicted - true| joint state, degrees for revolute and metres for prismatic joints; the
  predicted state is sign-aligned with the true axis first (a rotation by s about a equals a
  rotation by -s about -a).
* Dist: mean 3D distance between source points moved by the true joint and their predicted
  correspondences (metres); measures correspondence quality independently of the fit.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .joints import Joint


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise ValueError("axis has zero length; a static joint has no axis")
    return v / n


def axis_angle_error(axis_pred: np.ndarray, axis_gt: np.ndarray) -> float:
    """Sign-invariant angle (degrees, in [0, 90]) between two axis directions [3]."""
    c = abs(float(np.dot(_unit(axis_pred), _unit(axis_gt))))
    return float(np.degrees(np.arccos(min(c, 1.0))))


def axis_position_error(pivot_pred: np.ndarray, axis_pred: np.ndarray, pivot_gt: np.ndarray, axis_gt: np.ndarray) -> float:
    """Distance between the lines ``pivot_pred + s axis_pred`` and ``pivot_gt + s axis_gt`` (metres)."""
    d1, d2 = _unit(axis_pred), _unit(axis_gt)
    diff = np.asarray(pivot_gt, dtype=np.float64) - np.asarray(pivot_pred, dtype=np.float64)
    n = np.cross(d1, d2)
    nn = np.linalg.norm(n)
    if nn < 1e-8:  # parallel lines
        return float(np.linalg.norm(np.cross(diff, d1)))
    return float(abs(np.dot(diff, n)) / nn)


def state_error(pred: Joint, gt: Joint) -> Optional[float]:
    """Joint state error (degrees for revolute, metres for prismatic); None when types differ.

    A static prediction counts as zero motion: the error is the true state's magnitude.
    """
    if pred.type == "static":
        return float(np.degrees(abs(gt.state))) if gt.type == "revolute" else abs(gt.state)
    if pred.type != gt.type or gt.type == "static":
        return None
    sign = 1.0 if np.dot(pred.axis, gt.axis) >= 0 else -1.0
    err = abs(sign * pred.state - gt.state)
    return float(np.degrees(err)) if gt.type == "revolute" else float(err)


def correspondence_distance(p_src: np.ndarray, p_dst_pred: np.ndarray, gt: Joint) -> float:
    """Mean ``||gt(p_src) - p_dst_pred||`` over matched points ``[N, 3]`` (metres); 0 for N = 0 is not allowed."""
    a = np.asarray(p_src, dtype=np.float64)
    b = np.asarray(p_dst_pred, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2 or len(a) == 0:
        raise ValueError(f"need matched non-empty [N, 3] point sets, got {a.shape} and {b.shape}")
    return float(np.linalg.norm(gt.apply(a) - b, axis=1).mean())


def joint_errors(pred: Joint, gt: Joint) -> dict:
    """Angle (deg), Pos (m, revolute only), State and type agreement of a prediction vs the truth.

    A static prediction scores the worst axis angle (90 degrees) and no position. Entries that are
    undefined for the pair of types are None.
    """
    if gt.type == "static":
        raise ValueError("ground truth must be a moving (revolute or prismatic) joint")
    out = {"angle": 90.0, "pos": None, "state": state_error(pred, gt), "type_ok": pred.type == gt.type}
    if pred.type != "static":
        out["angle"] = axis_angle_error(pred.axis, gt.axis)
        if pred.type == "revolute" and gt.type == "revolute":
            out["pos"] = axis_position_error(pred.pivot, pred.axis, gt.pivot, gt.axis)
    return out
