"""Small ``mujoco.MjSpec`` builders: offscreen buffer size, look-at cameras, photo materials."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..camera import look_at
from .gl_camera import mujoco_camera_quat
from .engine import mujoco


def set_offscreen_size(spec: "mujoco.MjSpec", height: int, width: int) -> None:
    """Make the model's offscreen framebuffer at least ``height x width`` pixels."""
    g = spec.visual.global_
    g.offheight, g.offwidth = max(int(g.offheight), int(height)), max(int(g.offwidth), int(width))


def add_look_at_camera(body: "mujoco.MjsBody", name: str, eye: Sequence[float], target: Sequence[float],
                       fovy_deg: float = 45.0, up: Sequence[float] = (0.0, 0.0, 1.0)) -> "mujoco.MjsCamera":
    """Add a fixed camera at ``eye`` (in ``body``'s frame, e.g. ``spec.worldbody``) looking at
    ``target``, with ``up`` appearing upward and vertical field of view ``fovy_deg``."""
    if not 0 < fovy_deg < 180:
        raise ValueError(f"fovy_deg must be in (0, 180), got {fovy_deg}")
    T = look_at(eye, target, up)  # [4, 4] world -> camera (doduo frame)
    return body.add_camera(name=name, pos=np.asarray(eye, dtype=np.float64), quat=mujoco_camera_quat(T), fovy=float(fovy_deg))


def fovy_for_intrinsics(fx: float, height: int) -> float:
    """Vertical field of view (degrees) of a MuJoCo ``fovy`` camera whose images of ``height`` rows
    have focal length ``fx`` (= ``fy``) pixels."""
    return float(np.degrees(2 * np.arctan(0.5 * height / fx)))


def add_photo_material(spec: "mujoco.MjSpec", name: str, image: np.ndarray, texrepeat: Sequence[float] = (1.0, 1.0),
                       specular: float = 0.1, shininess: float = 0.2) -> "mujoco.MjsMaterial":
    """Add a 2D texture holding ``image`` and a material ``name`` showing it.

    Args:
        image: ``[H, W, 3]`` uint8, first row on top. On a box geom every face shows the whole
            image stretched over it; on a plane it repeats ``texrepeat`` times over the plane.
    """
    img = np.ascontiguousarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"image must be [H, W, 3] uint8, got {img.shape} {img.dtype}")
    tex = spec.add_texture(name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           width=img.shape[1], height=img.shape[0], nchannel=3)
    tex.data = img.tobytes()
    mat = spec.add_material(name=name, texrepeat=[float(v) for v in texrepeat], specular=specular, shininess=shininess)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    return mat
