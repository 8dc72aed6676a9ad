"""Rigid peg-into-slot on MuJoCo: carry a square peg into a fixture's through-slot and insert it.

The peg is a 4 x 4 x 6 cm box on a free joint; the fixture is a 14 x 14 x 4 cm block (four fixed
wall boxes) around a 4.8 cm square through-slot, i.e. 4 mm of clearance on each side. The gripper
welds itself to the peg at the pick point (keeping the peg's orientation) and lowers it at the
place point; contact with the walls decides whether it goes in: a peg lowered more than the
clearance off the slot lands on the rim, and whatever happens on release (it stays, tips or slides
in) is the engine's doing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim import mujoco
from .grasp import BodyGrip, GraspConfig
from .scene import Camera, Physics, SceneParts, photo
from .tasks import Evaluation, Task
from .world import World

# triangles of a unit box over its corners (x, y, z) in {-1, 1}^3, index = 4 * (x > 0) + 2 * (y > 0) + (z > 0)
_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)  # [8, 3]
_BOX_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


@dataclass(frozen=True)
class PegGeometry:
    """Sizes in metres: peg side/height and mass, fixture outer side/height, slot side, fixture centre."""

    peg_side: float = 0.04
    peg_height: float = 0.06
    peg_mass: float = 0.05
    block_side: float = 0.14
    block_height: float = 0.04
    slot_side: float = 0.048
    centre: tuple[float, float] = (0.0, 0.07)

    @property
    def clearance(self) -> float:
        """Free play of the peg in the slot along x and y (each side)."""
        return 0.5 * (self.slot_side - self.peg_side)


def peg_parts(g: PegGeometry, physics: Physics) -> SceneParts:
    """MJCF of the fixture walls, the peg (free joint) and the gripper's inactive weld to it."""
    wall = 0.5 * (g.block_side - g.slot_side)
    off = 0.5 * (g.slot_side + wall)
    cx, cy, hz = g.centre[0], g.centre[1], 0.5 * g.block_height
    walls = [(cx + s * off, cy, 0.5 * wall, 0.5 * g.block_side) for s in (-1, 1)]
    walls += [(cx, cy + s * off, 0.5 * g.slot_side, 0.5 * wall) for s in (-1, 1)]
    body = "\n".join(f'<geom name="wall{i}" type="box" pos="{x} {y} {hz}" size="{sx} {sy} {hz}" material="brick" '
                     f'friction="0.5 0.005 0.0001" solref="0.004 1" solimp="0.99 0.999 0.0005"/>' for i, (x, y, sx, sy) in enumerate(walls))
    h = 0.5 * g.peg_height
    body += f"""
    <body name="peg" pos="0 0 {h}">
      <freejoint name="peg"/>
      <geom name="peg" type="box" size="{0.5 * g.peg_side} {0.5 * g.peg_side} {h}" mass="{g.peg_mass}" material="coffee"
            friction="0.5 0.005 0.0001" solref="0.004 1" solimp="0.99 0.999 0.0005"/>
    </body>"""
    equality = '<weld name="grip_peg" body1="gripper" body2="peg" active="false" solref="0.02 1" solimp="0.9 0.95 0.001"/>'
    return SceneParts(body=body, equality=equality, materials={"brick": photo("brick"), "coffee": photo("coffee")},
                      physics=physics)


class PegTask(Task):
    """Peg insertion; success: the peg is inside the slot (horizontally within the opening, its
    bottom below half the fixture's height), i.e. it went in past the walls.

    Args:
        geometry: sizes of the peg and fixture.
        distance: range of start distances from the slot (metres).
        grasp: gripper settings (``max_reach`` from the peg's surface; ``lift`` clears the fixture).
        physics: engine settings.
        camera: the camera.
    """

    name = "peg"

    def __init__(self, geometry: PegGeometry = PegGeometry(), distance: tuple[float, float] = (0.12, 0.17),
                 grasp: GraspConfig = GraspConfig(max_reach=0.02, lift=0.06, speed=0.3, gain=0.0),
                 physics: Physics = Physics(timestep=0.002), camera: Camera = Camera()):
        self.geometry, self.distance, self.grasp = geometry, distance, grasp
        self.world = World(peg_parts(geometry, physics), camera)
        m = self.world.model
        self._geom = m.geom("peg").id
        self._body = m.body("peg").id
        self._qadr = int(m.jnt_qposadr[m.joint("peg").id])
        geom = self._geom
        self.world.object_mask = lambda f: f.seg == geom

    def grip(self) -> BodyGrip:
        return BodyGrip(self.world, "peg", "grip_peg", lambda w, p: self.surface_distance(p), self.grasp)

    def pose(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The peg's centre ``[3]`` and rotation ``[3, 3]`` in ``state``."""
        self.world.restore(state)
        d = self.world.data
        return d.xpos[self._body].copy(), d.xmat[self._body].reshape(3, 3).copy()

    def surface(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos, rot = self.pose(state)
        half = 0.5 * np.array([self.geometry.peg_side, self.geometry.peg_side, self.geometry.peg_height])
        return pos + (_CORNERS * half) @ rot.T, _BOX_FACES

    def surface_distance(self, point: np.ndarray) -> float:
        """Distance from ``point`` [3] to the peg's box in the world's current state (0 inside)."""
        d = self.world.data
        local = d.xmat[self._body].reshape(3, 3).T @ (np.asarray(point, np.float64) - d.xpos[self._body])
        half = 0.5 * np.array([self.geometry.peg_side, self.geometry.peg_side, self.geometry.peg_height])
        return float(np.linalg.norm(np.maximum(0.0, np.abs(local) - half)))

    def rest_state(self, xy: tuple[float, float]) -> np.ndarray:
        """The peg standing upright at ``xy`` (on the table or in the slot), after settling."""
        w = self.world
        mujoco.mj_resetData(w.model, w.data)
        w.data.qpos[self._qadr:self._qadr + 7] = [xy[0], xy[1], 0.5 * self.geometry.peg_height + 1e-4, 1, 0, 0, 0]
        mujoco.mj_forward(w.model, w.data)
        w.settle(min_time=0.1, max_time=1.0, speed=self.grasp.settle_speed)
        return w.state()

    def evaluate(self, state: np.ndarray, goal: np.ndarray) -> Evaluation:
        """Inserted: the peg's centre within the slot opening horizontally and its bottom below half the fixture."""
        g = self.geometry
        pos, rot = self.pose(state)
        goal_pos, _ = self.pose(goal)
        bottom = pos[2] - 0.5 * g.peg_height * abs(rot[2, 2])
        d = np.abs(pos[:2] - np.asarray(g.centre))
        inserted = bool((d <= g.clearance + 1e-3).all() and bottom < 0.5 * g.block_height)
        return Evaluation(success=inserted, errors={"position": float(np.linalg.norm(pos - goal_pos))})

    def episode(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Goal: the peg inserted at the slot centre; start: the peg moved from there by a random offset.

        The offset points towards the camera half of the table (so the peg stays in view), its length
        is drawn from ``distance``; starts that touch the fixture or leave the view are redrawn.
        """
        rng = np.random.default_rng([int(seed), sum(map(ord, self.name))])
        g = self.geometry
        goal = self.rest_state(g.centre)
        keep_off = 0.5 * (g.block_side + g.peg_side) + 0.005  # closer than this along both axes: touches the fixture
        for _ in range(100):
            ang = rng.uniform(np.pi + 0.3, 2 * np.pi - 0.3)
            r = rng.uniform(*self.distance)
            xy = np.asarray(g.centre) + r * np.array([np.cos(ang), np.sin(ang)])
            if (np.abs(xy - np.asarray(g.centre)) < keep_off).all():
                continue
            start = self.rest_state(tuple(xy))
            if self.in_view(start):
                return start, goal
        raise RuntimeError("peg: no valid start found; widen PegTask.distance")

