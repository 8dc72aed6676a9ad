"""MuJoCo's OpenGL camera in the project's pinhole convention (:mod:`doduo.camera`).

MuJoCo renders with an OpenGL camera (x right, y up, looking down -z) whose frustum at the near
plane ``n`` spans ``[l, r] x [b, t]``; the image rows come back top first. doduo's camera frame is
x right, y down, z forward, with pixel centres at integer coordinates (:mod:`doduo.conventions`).
For an image of ``W x H`` pixels, an eye point ``(X, Y, Z)`` in doduo's frame lands at

    x = fx X / Z + cx,  fx = n W / (r - l),  cx = (W - 1) / 2 - (r + l) / (r - l) * W / 2
    y = fy Y / Z + cy,  fy = n H / (t - b),  cy = (H - 1) / 2 + (t + b) / (t - b) * H / 2

(the OpenGL pixel i spans NDC ``[2i / W - 1, 2(i + 1) / W - 1]``, so its centre is at integer i).
For a ``fovy`` camera ``t = -b = n tan(fovy / 2)`` and ``r = -l = t W / H``: square pixels,
``fx = fy = H / (2 tan(fovy / 2))`` and the principal point at the image centre.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..camera import Intrinsics


def frustum_halfwidth(cam, height: int, width: int) -> float:
    """Half the frustum width at the near plane, as ``mjr_render`` sets it: the camera's own
    ``frustum_width`` (a half width, set for sensor-size cameras) when it has one, else the
    viewport's aspect times the half height."""
    if cam.frustum_width:
        return float(cam.frustum_width)
    return 0.5 * (width / height) * float(cam.frustum_top - cam.frustum_bottom)


def gl_intrinsics(cam, height: int, width: int) -> Intrinsics:
    """``(fx, fy, cx, cy)`` of a ``mujoco.MjvGLCamera`` rendered to ``height x width`` pixels."""
    if cam.orthographic:
        raise ValueError("orthographic MuJoCo cameras have no pinhole intrinsics; use a perspective camera")
    n = float(cam.frustum_near)
    hw = frustum_halfwidth(cam, height, width)
    left, right = float(cam.frustum_center) - hw, float(cam.frustum_center) + hw
    bottom, top = float(cam.frustum_bottom), float(cam.frustum_top)
    fx = n * width / (right - left)
    fy = n * height / (top - bottom)
    cx = (width - 1) / 2.0 - (right + left) / (right - left) * width / 2.0
    cy = (height - 1) / 2.0 + (top + bottom) / (top - bottom) * height / 2.0
    return (fx, fy, cx, cy)


def gl_cam_to_world(cam) -> np.ndarray:
    """``[4, 4]`` camera -> world pose of a ``mujoco.MjvGLCamera`` in doduo's camera frame
    (columns: x right = forward x up, y down = -up, z forward)."""
    forward = np.asarray(cam.forward, dtype=np.float64)
    up = np.asarray(cam.up, dtype=np.float64)
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    right = right / np.linalg.norm(right)
    down = np.cross(forward, right)  # = -up, re-orthogonalised
    T = np.eye(4)
    T[:3, :3] = np.stack([right, down, forward], 1)  # [3, 3] columns = camera axes in world coordinates
    T[:3, 3] = np.asarray(cam.pos, dtype=np.float64)
    return T


def mujoco_camera_quat(world_to_camera: np.ndarray) -> np.ndarray:
    """MuJoCo camera orientation (quaternion w, x, y, z) for a doduo world -> camera pose
    (``p_cam = R p_world + t``, e.g. :func:`doduo.camera.look_at`): MuJoCo's camera axes are
    (x, -y, -z) of doduo's."""
    R = np.asarray(world_to_camera, dtype=np.float64)[:3, :3]
    frame = R.T @ np.diag([1.0, -1.0, -1.0])  # [3, 3] columns = MuJoCo camera axes in world coordinates
    x, y, z, w = Rotation.from_matrix(frame).as_quat()
    return np.array([w, x, y, z])
