"""The tabletop scene in MuJoCo: a textured table, a light, a fixed RGB-D camera and a mocap gripper.

World frame: metres, z up, table plane ``z = 0``. The camera looks down at the table from the
front (``-y``) at about 60 degrees. A task adds its object (MJCF text) and compiles the scene with
:func:`build_model`; observations are rendered by :class:`doduo.sim.Renderer`.

The gripper is a mocap body (``gripper``) with a small sphere that collides with nothing; it holds
objects through equality constraints that the tasks declare inactive and switch on when grasping
(:mod:`doduo.manipulation.grasp`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Sequence

import numpy as np

from ..camera import look_at
from ..sim import add_look_at_camera, add_photo_material, mujoco, set_offscreen_size

CAMERA_NAME = "front"
GRIPPER = "gripper"
PARK = (0.0, 0.0, 1.0)  # gripper position when idle: above and behind the camera, out of view


@dataclass(frozen=True)
class Camera:
    """A fixed pinhole RGB-D camera.

    Attributes:
        eye: camera centre in world coordinates (metres).
        target: world point at the image centre.
        fovy_deg: vertical field of view (MuJoCo's ``fovy``; square images have the same horizontal one).
        size: image ``(H, W)``.
    """

    eye: tuple[float, float, float] = (0.0, -0.26, 0.46)
    target: tuple[float, float, float] = (0.0, 0.02, 0.0)
    fovy_deg: float = 45.0
    size: tuple[int, int] = (256, 256)

    @property
    def world_to_camera(self) -> np.ndarray:
        """``[4, 4]`` world -> camera transform (camera x right, y down, z forward)."""
        return look_at(self.eye, self.target)


@dataclass(frozen=True)
class Physics:
    """Engine settings of a scene (``<option>``).

    Attributes:
        timestep: seconds per ``mj_step``.
        integrator: MuJoCo integrator; ``discrete`` integrates flex elasticity implicitly.
        solver: constraint solver.
        iterations: solver iterations per step.
        tolerance: solver tolerance.
        cone: friction cone.
    """

    timestep: float = 0.01
    integrator: str = "discrete"
    solver: str = "Newton"
    iterations: int = 30
    tolerance: float = 1e-6
    cone: str = "pyramidal"

    def xml(self) -> str:
        """The ``<option>`` element."""
        return (f'<option timestep="{self.timestep}" integrator="{self.integrator}" solver="{self.solver}" '
                f'iterations="{self.iterations}" tolerance="{self.tolerance}" cone="{self.cone}"/>')


@dataclass(frozen=True)
class SceneParts:
    """What a task adds to the scene.

    Attributes:
        body: MJCF elements inside ``<worldbody>`` (the object, fixtures).
        equality: MJCF elements inside ``<equality>`` (the gripper's inactive grasp constraints).
        materials: material name -> ``[H, W, 3]`` uint8 photo shown by it.
        physics: engine settings.
    """

    body: str
    equality: str = ""
    materials: dict = field(default_factory=dict)
    physics: Physics = field(default_factory=Physics)


def _gray(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 3 else np.repeat(img[..., None], 3, axis=2)


@lru_cache(maxsize=None)
def photo(name: str) -> np.ndarray:
    """A bundled scikit-image photograph as ``[H, W, 3]`` uint8 (read-only; cached)."""
    from skimage import data

    img = _gray(np.asarray(getattr(data, name)()))[..., :3]
    img = np.ascontiguousarray(img.astype(np.uint8))
    img.setflags(write=False)
    return img


@lru_cache(maxsize=None)
def table_texture() -> np.ndarray:
    """A light wooden-looking table top: warm colour modulated by the ``gravel`` photo at low contrast."""
    g = photo("gravel")[..., 0].astype(np.float64) / 255.0
    base = np.array([196.0, 170.0, 132.0])
    out = np.clip(base * (0.9 + 0.2 * (g[..., None] - 0.5)), 0, 255).astype(np.uint8)
    out.setflags(write=False)
    return out


def scene_xml(parts: SceneParts, table_side: float = 0.9) -> str:
    """The whole MJCF document (without camera and textures, which :func:`build_model` adds)."""
    h = 0.5 * table_side
    return f"""<mujoco model="doduo_tabletop">
  {parts.physics.xml()}
  <visual><headlight ambient="0.45 0.45 0.45" diffuse="0.35 0.35 0.35" specular="0 0 0"/></visual>
  <worldbody>
    <light name="sun" pos="0.3 -0.4 1.0" dir="-0.3 0.4 -1.0" directional="true" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <geom name="table" type="plane" size="{h} {h} 0.01" material="table" friction="0.8 0.005 0.0001"/>
    <body name="{GRIPPER}" mocap="true" pos="{PARK[0]} {PARK[1]} {PARK[2]}">
      <geom name="gripper_tip" type="sphere" size="0.006" contype="0" conaffinity="0" rgba="0.9 0.1 0.1 1"/>
    </body>
    {parts.body}
  </worldbody>
  <equality>{parts.equality}</equality>
</mujoco>"""


def build_model(parts: SceneParts, camera: Camera) -> "mujoco.MjModel":
    """Compile the scene: table, light, camera ``front``, gripper and the task's parts."""
    spec = mujoco.MjSpec.from_string(scene_xml(parts))
    add_photo_material(spec, "table", table_texture(), texrepeat=(3.0, 3.0), specular=0.0)
    for name, image in parts.materials.items():
        add_photo_material(spec, name, np.asarray(image, np.uint8), specular=0.0)
    add_look_at_camera(spec.worldbody, CAMERA_NAME, camera.eye, camera.target, camera.fovy_deg)
    set_offscreen_size(spec, *camera.size)
    return spec.compile()


def floats(values: np.ndarray, digits: int = 6) -> str:
    """Numbers as the space-separated text MJCF attributes take."""
    return " ".join(f"{v:.{digits}g}" for v in np.asarray(values, np.float64).ravel())


def as_point(values: Sequence[float]) -> np.ndarray:
    """A finite ``[3]`` point, or a one-line ValueError."""
    p = np.asarray(values, np.float64).reshape(-1)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise ValueError(f"expected a finite 3D point, got {values!r}")
    return p
