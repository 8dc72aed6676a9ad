"""The gripper: grasp at a point, lift, carry, lower, release, let the scene settle.

The gripper is a mocap body that collides with nothing; it holds what it grasps through equality
constraints declared inactive in the scene and switched on at the grasp:

* :class:`VertexGrip` (deformables): a ``connect`` constraint from the gripper to each flex vertex of
  a pinch -- the surface vertex nearest to the pick point and the vertices within ``pinch_radius``
  of it horizontally and ``pinch_depth`` below it (through the cloth's layers or the plush's body);
* :class:`BodyGrip` (rigid objects): a ``weld`` of the gripper to the body, keeping their relative
  pose at the grasp.

The constraints are soft (MuJoCo's solver reference), so a held point lags behind a moving gripper
under load; the gripper corrects for this with integral feedback on the held point's horizontal
position, as a position-controlled arm would (not vertically, where it would press into the table).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..sim import mujoco
from .bodies import FlexBody
from .scene import as_point
from .world import World


@dataclass(frozen=True)
class GraspConfig:
    """How the gripper moves.

    Attributes:
        max_reach: if nothing graspable lies this close to the pick point, the grasp misses.
        pinch_radius: flex vertices within this horizontal distance of the grasped one are held too.
        pinch_depth: how far below the grasped vertex the pinch reaches.
        lift: the gripper rises this far above the higher of pick and place before moving across.
        speed: gripper speed in m/s.
        hold: seconds the gripper stays at the place point before releasing.
        gain: integral gain (1/s) of the feedback on the held point's horizontal position.
        max_correction: bound on the feedback offset (metres).
        settle_min, settle_max: bounds on the time (s) simulated after release.
        settle_speed: the scene has settled when no degree of freedom moves faster than this.
        min_height: held points are never lowered below this height (the table contact).
    """

    max_reach: float = 0.03
    pinch_radius: float = 0.016
    pinch_depth: float = 0.05
    lift: float = 0.04
    speed: float = 0.3
    hold: float = 0.3
    gain: float = 10.0
    max_correction: float = 0.02
    settle_min: float = 0.2
    settle_max: float = 2.0
    settle_speed: float = 0.01
    min_height: float = 0.0


class Grip(Protocol):
    """A way of holding the object."""

    def attach(self, world: World, pick: np.ndarray) -> bool:
        """Grasp at ``pick`` [3]; False when nothing is within reach."""

    def held_point(self, world: World) -> np.ndarray:
        """``[3]`` world position of the grasped point."""

    def release(self, world: World) -> None:
        """Let go."""


def connect_constraints(body: FlexBody, gripper: str = "gripper") -> str:
    """MJCF ``connect`` constraints (inactive) from the gripper to every surface vertex of ``body``."""
    return "\n".join(f'<connect name="grip_{body.name}_{i}" body1="{gripper}" body2="{body.name}_{i}" anchor="0 0 0" '
                     f'active="false" solref="0.02 1" solimp="0.999 0.9999 0.001"/>' for i in body.surface)


class VertexGrip:
    """Pinch grasp of a flex: ``connect`` constraints to the vertices of a pinch.

    Args:
        world: the scene (with :func:`connect_constraints` of ``body``).
        body: the flex body.
        config: pinch size and reach.
    """

    def __init__(self, world: World, body: FlexBody, config: GraspConfig = GraspConfig()):
        self.body, self.config = body, config
        self.flex = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_FLEX, body.name)
        self.vertadr = int(world.model.flex_vertadr[self.flex])
        self.surface = body.surface
        self.eq = {int(i): mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_EQUALITY, f"grip_{body.name}_{i}")
                   for i in self.surface}
        self.grasped = -1
        self.pinch = np.zeros(0, np.int64)

    def vertices(self, world: World) -> np.ndarray:
        """``[N, 3]`` current world positions of the flex vertices."""
        return world.data.flexvert_xpos[self.vertadr:self.vertadr + len(self.body.points)].copy()

    def attach(self, world: World, pick: np.ndarray) -> bool:
        x = self.vertices(world)
        d = np.linalg.norm(x[self.surface] - pick, axis=1)
        k = int(np.argmin(d))
        if d[k] > self.config.max_reach:
            return False
        g = int(self.surface[k])
        horiz = np.linalg.norm(x[self.surface, :2] - x[g, :2], axis=1)
        below = (x[self.surface, 2] <= x[g, 2] + 1e-6) & (x[self.surface, 2] >= x[g, 2] - self.config.pinch_depth)
        self.pinch = self.surface[(horiz <= self.config.pinch_radius) & below]
        self.grasped = g
        grip = world.data.mocap_pos[world.gripper]
        for i in self.pinch:
            e = self.eq[int(i)]
            world.model.eq_data[e, 0:3] = x[i] - grip  # anchor in the gripper's frame (identity orientation)
            world.model.eq_data[e, 3:6] = 0.0  # the vertex body's origin is the vertex
            world.data.eq_active[e] = 1
        return True

    def held_point(self, world: World) -> np.ndarray:
        return world.data.flexvert_xpos[self.vertadr + self.grasped].copy()

    def release(self, world: World) -> None:
        for i in self.pinch:
            world.data.eq_active[self.eq[int(i)]] = 0
        self.pinch = np.zeros(0, np.int64)


class BodyGrip:
    """Rigid grasp: a ``weld`` from the gripper to a body, within ``max_reach`` of its surface.

    Args:
        world: the scene (with an inactive weld ``eq_name`` from the gripper to ``body_name``).
        body_name: the rigid body.
        eq_name: the weld constraint.
        distance: ``(world, point) -> metres`` from a point to the body's surface (0 inside).
        config: reach.
    """

    def __init__(self, world: World, body_name: str, eq_name: str, distance, config: GraspConfig = GraspConfig()):
        self.body = world.model.body(body_name).id
        self.eq = world.model.equality(eq_name).id
        self.distance, self.config = distance, config
        self.local = np.zeros(3)

    def attach(self, world: World, pick: np.ndarray) -> bool:
        if self.distance(world, pick) > self.config.max_reach:
            return False
        d, m = world.data, world.model
        grip = d.mocap_pos[world.gripper].copy()
        pos, rot = d.xpos[self.body].copy(), d.xmat[self.body].reshape(3, 3).copy()
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        self.local = rot.T @ (pick - pos)  # the grasped point in the body's frame
        m.eq_data[self.eq, 0:3] = 0.0  # anchor: the body's origin
        m.eq_data[self.eq, 3:6] = pos - grip  # the body's origin in the gripper's frame (identity orientation)
        m.eq_data[self.eq, 6:10] = quat  # the body's orientation relative to the gripper
        m.eq_data[self.eq, 10] = 1.0  # torque scale
        d.eq_active[self.eq] = 1
        return True

    def held_point(self, world: World) -> np.ndarray:
        d = world.data
        return d.xpos[self.body] + d.xmat[self.body].reshape(3, 3) @ self.local

    def release(self, world: World) -> None:
        world.data.eq_active[self.eq] = 0


def gripper_path(start: np.ndarray, end: np.ndarray, lift: float, step_len: float) -> np.ndarray:
    """Up, across and down from ``start`` [3] to ``end`` [3]: positions [T, 3] spaced by ``step_len``."""
    top = max(start[2], end[2]) + lift
    way = np.array([start, [start[0], start[1], top], [end[0], end[1], top], end], dtype=np.float64)
    seg = np.linalg.norm(np.diff(way, axis=0), axis=1)  # [3]
    total = seg.sum()
    n = max(1, int(np.ceil(total / step_len)))
    s = np.linspace(0.0, total, n + 1)[1:]
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return np.stack([np.interp(s, cum, way[:, k]) for k in range(3)], 1)


@dataclass
class PickPlaceResult:
    """Outcome of one pick-and-place.

    Attributes:
        grasped: whether the gripper held something.
        steps: simulated steps.
        frames: states recorded along the way (for rollouts), possibly empty.
        placed: ``[3]`` held point at release (NaN when the grasp missed).
        error: distance between the held point and the place target at release (NaN when missed).
    """

    grasped: bool
    steps: int = 0
    frames: list = field(default_factory=list)
    placed: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    error: float = float("nan")


def pick_and_place(world: World, grip: Grip, pick_xyz, place_xyz, config: GraspConfig = GraspConfig(),
                   record_every: int = 0) -> PickPlaceResult:
    """Grasp at ``pick_xyz``, carry the grasped point to ``place_xyz`` (world frame), release and settle.

    The world's current state is the start; on return it holds the settled end state. On a miss
    nothing is simulated.

    Args:
        world: the scene.
        grip: how the object is held.
        pick_xyz: ``[3]`` where the gripper closes.
        place_xyz: ``[3]`` where the grasped point is released (raised to ``config.min_height``).
        config: gripper settings.
        record_every: record the state every this many steps (0 = no frames).
    """
    pick, place = as_point(pick_xyz), as_point(place_xyz)
    place = np.array([place[0], place[1], max(place[2], config.min_height)])
    d = world.data
    d.mocap_pos[world.gripper] = pick
    mujoco.mj_forward(world.model, d)
    if not grip.attach(world, pick):
        world.park_gripper()
        return PickPlaceResult(grasped=False)
    start = grip.held_point(world)
    frames: list = []
    path = gripper_path(start, place, config.lift, config.speed * world.dt)  # [T, 3] targets of the held point
    hold = np.repeat(place[None], max(1, int(round(config.hold / world.dt))), 0)
    offset = pick - start  # gripper minus held point at the grasp
    correction = np.zeros(3)
    steps = 0
    for target in np.concatenate([path, hold]):
        d.mocap_pos[world.gripper] = target + offset + correction
        world.step()
        steps += 1
        correction[:2] += config.gain * world.dt * (target - grip.held_point(world))[:2]
        correction = np.clip(correction, -config.max_correction, config.max_correction)
        if record_every and steps % record_every == 0:
            frames.append(world.state())
    placed = grip.held_point(world)
    grip.release(world)
    world.park_gripper()
    steps += world.settle(config.settle_min, config.settle_max, config.settle_speed, frames,
                          record_every)
    return PickPlaceResult(grasped=True, steps=steps, frames=frames, placed=placed,
                           error=float(np.linalg.norm(placed - place)))
