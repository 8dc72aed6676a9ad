"""Articulated objects of the rendered benchmark as MuJoCo bodies: a cabinet (hinge door), a laptop
(hinge lid) and a drawer (slide), built from photo-textured box geoms.

Object frame = world frame: x right, y towards the back, z up (metres); the front faces -y and the
object stands on z = 0. Each builder adds a static ``<kind>_base`` body and a moving ``<kind>_part``
body (its child) with one joint ``<kind>_joint`` whose position ``qpos`` is the opening (radians or
metres) from the closed pose: the part's geoms are placed closed, so ``qpos = 0`` is closed.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..sim.engine import mujoco
from ..sim.spec import add_photo_material
from .photos import GREY_PHOTOS, PHOTOS, photo_texture, random_texture

__all__ = ["ArticulatedObject", "OBJECTS", "cabinet", "laptop", "drawer", "PHOTOS", "GREY_PHOTOS", "photo_texture", "random_texture"]


@dataclass
class ArticulatedObject:
    """What a builder added to the spec.

    Attributes:
        name: object kind.
        base: name of the static body.
        part: name of the moving body.
        joint: name of the joint (hinge or slide) between them.
        joint_type: ``"revolute"`` (hinge) or ``"prismatic"`` (slide); positive states open the part.
        state_range: (min, max) joint state drawn by the benchmark.
        centre: ``[3]`` a point to aim cameras at.
        radius: rough object size (metres) for camera placement.
    """

    name: str
    base: str
    part: str
    joint: str
    joint_type: str
    state_range: tuple
    centre: np.ndarray
    radius: float


def _photo(spec: "mujoco.MjSpec", rng: np.random.Generator) -> str:
    """A new material with a random photo texture; returns its name."""
    name = f"photo{len(spec.materials)}"
    add_photo_material(spec, name, random_texture(rng))
    return name


def _slab(body: "mujoco.MjsBody", size: Sequence[float], centre: Sequence[float], material: str) -> None:
    """A box geom of full ``size`` (x, y, z) centred at ``centre`` in ``body``'s frame."""
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[s / 2 for s in size], pos=list(centre), material=material)


def _hollow_body(body: "mujoco.MjsBody", w: float, d: float, h: float, t: float, material: str, z0: float = 0.0) -> None:
    """Back, sides, top and bottom of a box open at the front (-y)."""
    _slab(body, (w, t, h), (0, d / 2 - t / 2, z0 + h / 2), material)
    _slab(body, (t, d, h), (-w / 2 + t / 2, 0, z0 + h / 2), material)
    _slab(body, (t, d, h), (w / 2 - t / 2, 0, z0 + h / 2), material)
    _slab(body, (w, d, t), (0, 0, z0 + h - t / 2), material)
    _slab(body, (w, d, t), (0, 0, z0 + t / 2), material)


def _bodies(spec: "mujoco.MjSpec", kind: str, joint_type: str, axis: Sequence[float], pivot: Sequence[float],
            state_range: tuple) -> tuple:
    """The ``<kind>_base`` body in the world and its ``<kind>_part`` child with the joint."""
    base = spec.worldbody.add_body(name=f"{kind}_base")
    part = base.add_body(name=f"{kind}_part")
    jtype = mujoco.mjtJoint.mjJNT_HINGE if joint_type == "revolute" else mujoco.mjtJoint.mjJNT_SLIDE
    part.add_joint(name=f"{kind}_joint", type=jtype, axis=list(axis), pos=list(pivot), range=list(state_range))
    return base, part


def _object(kind: str, joint_type: str, state_range: tuple, centre: Sequence[float], radius: float) -> ArticulatedObject:
    return ArticulatedObject(kind, f"{kind}_base", f"{kind}_part", f"{kind}_joint", joint_type, state_range,
                             np.asarray(centre, dtype=np.float64), radius)


def cabinet(spec: "mujoco.MjSpec", rng: np.random.Generator) -> ArticulatedObject:
    """A cabinet whose front door turns about a vertical hinge at its left edge (opens outwards)."""
    s = rng.uniform(0.85, 1.15)
    w, d, h, t = 0.5 * s, 0.4 * s, 0.7 * s, 0.02
    state_range = (0.0, np.radians(100))
    base, part = _bodies(spec, "cabinet", "revolute", (0.0, 0.0, -1.0), (-w / 2, -d / 2 - t, 0.0), state_range)
    _hollow_body(base, w, d, h, t, _photo(spec, rng))
    _slab(part, (w, t, h), (0, -d / 2 - t / 2, h / 2), _photo(spec, rng))
    return _object("cabinet", "revolute", state_range, (0, -0.1, h / 2), 0.6 * s)


def laptop(spec: "mujoco.MjSpec", rng: np.random.Generator) -> ArticulatedObject:
    """A laptop whose lid turns about the hinge along the back edge of its base."""
    s = rng.uniform(0.9, 1.2)
    w, d, tb, tl = 0.34 * s, 0.24 * s, 0.02, 0.01
    state_range = (np.radians(25), np.radians(125))
    base, part = _bodies(spec, "laptop", "revolute", (-1.0, 0.0, 0.0), (0.0, d / 2, tb), state_range)
    _slab(base, (w, d, tb), (0, 0, tb / 2), _photo(spec, rng))
    _slab(part, (w, d, tl), (0, 0, tb + tl / 2), _photo(spec, rng))
    return _object("laptop", "revolute", state_range, (0, 0.02, 0.08), 0.3 * s)


def drawer(spec: "mujoco.MjSpec", rng: np.random.Generator) -> ArticulatedObject:
    """A chest whose drawer slides out of the front (-y)."""
    s = rng.uniform(0.85, 1.15)
    w, d, h, t = 0.5 * s, 0.45 * s, 0.3 * s, 0.02
    state_range = (0.0, 0.3 * s)
    base, part = _bodies(spec, "drawer", "prismatic", (0.0, -1.0, 0.0), (0.0, -d / 2, h / 2), state_range)
    _hollow_body(base, w, d, h, t, _photo(spec, rng), z0=0.0)
    _slab(base, (w, d, 0.35 * s), (0, 0, h + 0.175 * s), _photo(spec, rng))  # a closed block on top
    iw, ih, idp = w - 2 * t - 0.01, h - 2 * t - 0.01, d - t - 0.02
    front, box = _photo(spec, rng), _photo(spec, rng)
    yc = -d / 2 + idp / 2
    _slab(part, (w - 0.004, t, h - 0.004), (0, -d / 2 - t / 2, h / 2), front)
    _slab(part, (iw, idp, t), (0, yc, t + 0.005 + t / 2), box)
    _slab(part, (t, idp, ih * 0.6), (-iw / 2 + t / 2, yc, t + 0.005 + ih * 0.3), box)
    _slab(part, (t, idp, ih * 0.6), (iw / 2 - t / 2, yc, t + 0.005 + ih * 0.3), box)
    _slab(part, (iw, t, ih * 0.6), (0, yc + idp / 2 - t / 2, t + 0.005 + ih * 0.3), box)
    return _object("drawer", "prismatic", state_range, (0, -0.1, h / 2), 0.55 * s)


OBJECTS: dict[str, Callable[["mujoco.MjSpec", np.random.Generator], ArticulatedObject]] = {
    "cabinet": cabinet, "laptop": laptop, "drawer": drawer}
