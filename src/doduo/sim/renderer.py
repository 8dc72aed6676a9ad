"""Offscreen RGB, z-depth and segmentation of MJCF models through ``mujoco.Renderer``.

>>> from doduo.sim import Renderer, mujoco  # doctest: +SKIP
>>> model = mujoco.MjModel.from_xml_string(xml); data = mujoco.MjData(model); mujoco.mj_forward(model, data)  # doctest: +SKIP
>>> with Renderer(model, 240, 320) as r:  # doctest: +SKIP
...     frame = r.render(data, "front")
>>> frame.rgb.shape, frame.depth.shape, frame.seg.shape, frame.intrinsics  # doctest: +SKIP

Conventions: :mod:`doduo.sim.gl_camera` (doduo's camera frame and pixel centres).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from ..camera import Intrinsics, invert
from .backend import select_backend
from .gl_camera import gl_cam_to_world, gl_intrinsics
from .engine import mujoco


@dataclass
class Frame:
    """One rendered view.

    Attributes:
        rgb: ``[H, W, 3]`` uint8.
        depth: ``[H, W]`` float32 z-depth in metres (along the optical axis); 0 where no geometry.
        seg: ``[H, W]`` int32 geom id, -1 where no geom (background, or a non-geom object such as a flex).
        intrinsics: ``(fx, fy, cx, cy)`` in pixels, pixel centres at integers (:mod:`doduo.conventions`).
        cam_to_world: ``[4, 4]`` float64 pose; camera frame x right, y down, z forward.
        objects: ``[H, W, 2]`` int32 (object id, ``mujoco.mjtObj`` type) of every pixel, (-1, -1) background
            (flexes and skins have their own types here).
    """

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    intrinsics: Intrinsics
    cam_to_world: np.ndarray
    objects: Optional[np.ndarray] = None

    @property
    def world_to_camera(self) -> np.ndarray:
        """``[4, 4]`` inverse of :attr:`cam_to_world` (``p_cam = T[:3, :3] @ p_world + T[:3, 3]``)."""
        return invert(self.cam_to_world)


class Renderer:
    """Offscreen renderer of one ``mujoco.MjModel`` at a fixed image size (a context manager).

    Args:
        model: the compiled model; its ``vis.global_.offwidth / offheight`` must be at least the
            image size (:func:`doduo.sim.spec.set_offscreen_size`).
        height, width: image size in pixels.
        option: visualisation options (``mujoco.MjvOption``); default MuJoCo's.

    Raises:
        doduo.sim.backend.BackendError: no headless OpenGL backend works (the reasons are given).
        ValueError: the image is larger than the model's offscreen buffer.
    """

    def __init__(self, model: "mujoco.MjModel", height: int, width: int, option: Optional["mujoco.MjvOption"] = None) -> None:
        select_backend()
        off = model.vis.global_
        if height > off.offheight or width > off.offwidth:
            raise ValueError(f"image {height}x{width} exceeds the model's offscreen buffer {off.offheight}x{off.offwidth}; "
                             "raise <visual><global offheight=... offwidth=...> (doduo.sim.spec.set_offscreen_size)")
        self.model = model
        self.height, self.width = int(height), int(width)
        self._option = option
        self._renderer = mujoco.Renderer(model, self.height, self.width)

    def render(self, data: "mujoco.MjData", camera: Union[str, int]) -> Frame:
        """Render the MJCF camera ``camera`` (name or index) for the state in ``data`` (after
        ``mj_forward`` / ``mj_step``): colour, z-depth and segmentation of one scene update."""
        if self._renderer is None:
            raise RuntimeError("Renderer.render called after close()")
        if isinstance(camera, str) and mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise ValueError(f"no camera {camera!r} in the model; cameras: {names}")
        if isinstance(camera, int) and not 0 <= camera < self.model.ncam:
            raise ValueError(f"camera index {camera} out of range: the model has {self.model.ncam} cameras")
        r = self._renderer
        r.update_scene(data, camera, self._option)
        gl_cam = mujoco.mjv_averageCamera(r.scene.camera[0], r.scene.camera[1])  # what mjr_render draws with
        rgb = r.render().copy()  # [H, W, 3] uint8
        r.enable_depth_rendering()
        depth = r.render().copy()  # [H, W] float32 metres; the far plane where empty
        r.enable_segmentation_rendering()
        objects = r.render().copy()  # [H, W, 2] int32 (id, type)
        r.disable_segmentation_rendering()
        empty = objects[..., 1] < 0
        depth[empty] = 0.0
        seg = np.where(objects[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), objects[..., 0], -1).astype(np.int32)
        return Frame(rgb, depth, seg, gl_intrinsics(gl_cam, self.height, self.width), gl_cam_to_world(gl_cam), objects)

    def close(self) -> None:
        """Free the OpenGL context (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: the GL context may be gone already
            pass
