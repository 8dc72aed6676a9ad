"""MuJoCo simulation and offscreen rendering shared by the robotics applications.

* :mod:`.backend`: headless OpenGL backend (``MUJOCO_GL``: Mesa EGL or OSMesa), chosen before MuJoCo loads.
* :mod:`.engine`: ``mujoco`` imported after that, and the engine's version for reports.
* :mod:`.renderer`: :class:`Renderer` -> :class:`Frame` (RGB, z-depth, geom segmentation, intrinsics, pose).
* :mod:`.camera`: MuJoCo's OpenGL camera in doduo's pinhole convention (x right, y down, z forward).
* :mod:`.spec`: ``MjSpec`` helpers (look-at cameras, photo textures, offscreen buffer size).

>>> from doduo.sim import Renderer, mujoco, add_look_at_camera  # doctest: +SKIP
"""
from .backend import BackendError, select_backend
from .gl_camera import gl_cam_to_world, gl_intrinsics, mujoco_camera_quat
from .engine import engine_version, mujoco
from .renderer import Frame, Renderer
from .spec import add_look_at_camera, add_photo_material, fovy_for_intrinsics, set_offscreen_size

__all__ = [
    "BackendError", "select_backend", "gl_cam_to_world", "gl_intrinsics", "mujoco_camera_quat",
    "engine_version", "mujoco", "Frame", "Renderer",
    "add_look_at_camera", "add_photo_material", "fovy_for_intrinsics", "set_offscreen_size",
]
