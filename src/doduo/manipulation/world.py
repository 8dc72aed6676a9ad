"""A compiled MuJoCo scene with one ``MjData``: saving and restoring states, stepping, rendering.

A state is the engine's full integration state (``mj_getState`` with ``mjSTATE_INTEGRATION``:
time, positions, velocities, mocap poses, active equality constraints, solver warm start), a flat
``float64`` array. Restoring it and stepping gives bit-identical results, which makes episodes
seeded and deterministic.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..sim import Frame, Renderer, mujoco
from .scene import CAMERA_NAME, GRIPPER, PARK, Camera, SceneParts, build_model

STATE = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass
class Observation:
    """One RGB-D frame with ground-truth segmentation (the simulator's stand-in for a segmenter).

    Attributes:
        rgb: ``[H, W, 3]`` uint8.
        depth: ``[H, W]`` float32 z-depth in metres, 0 = no surface.
        mask: ``[H, W]`` bool, True where the manipulated object is visible.
        intrinsics: ``(fx, fy, cx, cy)`` in pixels.
        cam_to_world: ``[4, 4]`` camera pose (x right, y down, z forward).
    """

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    intrinsics: tuple
    cam_to_world: np.ndarray


class World:
    """The model, its data, the camera and the renderer (created on first use).

    Args:
        parts: the task's MJCF parts.
        camera: the camera.
        object_mask: ``Frame -> [H, W] bool`` where the manipulated object is visible (settable later;
            None = nowhere).
    """

    def __init__(self, parts: SceneParts, camera: Camera, object_mask: Optional[Callable[[Frame], np.ndarray]] = None):
        self.camera = camera
        self.model = build_model(parts, camera)
        self.data = mujoco.MjData(self.model)
        self.object_mask = object_mask
        self.gripper = self.model.body(GRIPPER).mocapid[0]
        self._renderer: Optional[Renderer] = None
        mujoco.mj_forward(self.model, self.data)

    @property
    def dt(self) -> float:
        """Seconds per step."""
        return float(self.model.opt.timestep)

    def state(self) -> np.ndarray:
        """The current integration state (a copy)."""
        out = np.empty(mujoco.mj_stateSize(self.model, STATE))
        mujoco.mj_getState(self.model, self.data, out, STATE)
        return out

    def restore(self, state: np.ndarray) -> None:
        """Make ``state`` current (and recompute positions)."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_setState(self.model, self.data, np.asarray(state, np.float64), STATE)
        mujoco.mj_forward(self.model, self.data)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps."""
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)

    def park_gripper(self) -> None:
        """Move the gripper out of view (it collides with nothing)."""
        self.data.mocap_pos[self.gripper] = PARK

    def settle(self, min_time: float = 0.2, max_time: float = 2.0, speed: float = 0.01,
               frames: Optional[list] = None, record_every: int = 0) -> int:
        """Step until no degree of freedom moves faster than ``speed`` (m/s or rad/s); returns the steps taken."""
        steps, check = 0, max(1, int(round(0.05 / self.dt)))
        while steps * self.dt < max_time:
            self.step(check)
            steps += check
            if record_every and frames is not None and steps % record_every < check:
                frames.append(self.state())
            if steps * self.dt >= min_time and np.abs(self.data.qvel).max(initial=0.0) < speed:
                break
        return steps

    def render(self) -> Frame:
        """Render the camera for the current state."""
        if self._renderer is None:
            self._renderer = Renderer(self.model, *self.camera.size)
        return self._renderer.render(self.data, CAMERA_NAME)

    def observe(self, state: Optional[np.ndarray] = None) -> Observation:
        """RGB-D observation and object mask of ``state`` (default: the current one)."""
        if state is not None:
            self.restore(state)
        f = self.render()
        mask = self.object_mask(f) if self.object_mask is not None else np.zeros(f.depth.shape, bool)
        return Observation(rgb=f.rgb, depth=f.depth, mask=mask & (f.depth > 0), intrinsics=f.intrinsics,
                           cam_to_world=f.cam_to_world)
