"""Benchmark tasks: a common interface and the two deformable tasks (cloth sheet, plush toy) on MuJoCo.

A task owns its scene (:class:`doduo.manipulation.world.World`), executes a world-frame
pick-and-place with the gripper, makes seeded episodes (a start state and a goal reached from it by
random pick-and-places) and judges success. States are the engine's integration states
(:meth:`World.state`).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from ..camera import invert, project, transform
from ..sim import Frame, mujoco
from .bodies import FlexBody, FlexMaterial, cloth_sheet, placed, plush
from .geometry import lift
from .grasp import GraspConfig, VertexGrip, connect_constraints, pick_and_place
from .success import mean_point_error, mesh_chamfer
from .oracle import true_flow
from .scene import Camera, Physics, SceneParts, photo
from .world import Observation, World


@dataclass
class Outcome:
    """Result of executing one action: whether something was grasped, steps simulated, rollout states."""

    grasped: bool
    steps: int = 0
    frames: list = field(default_factory=list)


@dataclass
class Evaluation:
    """Success and error measures of a state against the goal (``errors`` in metres)."""

    success: bool
    errors: dict


class Task(ABC):
    """A tabletop task seen by a fixed camera; subclasses build :attr:`world` in their constructor."""

    name: str = "task"
    world: World
    grasp: GraspConfig

    @property
    def camera(self) -> Camera:
        """The task's camera."""
        return self.world.camera

    @abstractmethod
    def surface(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The object's surface mesh in ``state``: world vertices ``[V, 3]`` and triangles ``[F, 3]``."""

    @abstractmethod
    def grip(self):
        """A fresh :class:`doduo.manipulation.grasp.Grip` for this task's object."""

    @abstractmethod
    def episode(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """A seeded ``(start, goal)`` pair of states."""

    @abstractmethod
    def evaluate(self, state: np.ndarray, goal: np.ndarray) -> Evaluation:
        """Whether ``state`` reaches ``goal``."""

    def observe(self, state: np.ndarray) -> Observation:
        """RGB-D observation and object mask of ``state``."""
        return self.world.observe(state)

    def execute(self, state: np.ndarray, pick_xyz, place_xyz, record_every: int = 0,
                grasp: Optional[GraspConfig] = None) -> tuple[np.ndarray, Outcome]:
        """Pick at ``pick_xyz`` [3], place at ``place_xyz`` [3] (world frame) -> (new state, outcome).

        ``grasp`` overrides the task's gripper settings for this action.
        """
        self.world.restore(state)
        res = pick_and_place(self.world, self.grip(), pick_xyz, place_xyz, grasp or self.grasp, record_every)
        new = self.world.state() if res.grasped else np.array(state, copy=True)
        return new, Outcome(grasped=res.grasped, steps=res.steps, frames=res.frames)

    def oracle_flow(self, obs: Observation, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The exact flow ``[H, W, 2]`` of ``obs`` (rendered from ``state``) to ``goal``."""
        v_now, faces = self.surface(state)
        v_goal, _ = self.surface(goal)
        return true_flow(obs, v_now, v_goal, faces)

    def in_view(self, state: np.ndarray, margin: float = 4.0) -> bool:
        """True when every vertex of the object projects at least ``margin`` pixels inside the image."""
        v, _ = self.surface(state)
        obs = self.observe(state)
        px = project(transform(v, invert(obs.cam_to_world)), obs.intrinsics)
        h, w = obs.depth.shape
        return bool(((px >= margin) & (px <= np.array([w - 1 - margin, h - 1 - margin]))).all())


@dataclass(frozen=True)
class Perturbation:
    """How goals are made: ``count`` pick-and-places at random visible object points.

    Each moves its point horizontally by a length drawn from ``length`` (metres) in a random
    direction, the gripper rising ``lift`` metres on the way (higher than the policy's 4 cm, so that
    goals fold the body rather than only drag it). Start poses are offset by up to ``offset``
    metres and rotated by up to ``yaw`` radians.
    """

    count: int = 1
    lift: float = 0.08
    length: tuple[float, float] = (0.06, 0.12)
    offset: float = 0.02
    yaw: float = 0.3
    min_factor: float = 1.5  # the goal must be at least this many thresholds away from the start
    attempts: int = 10


def flex_mask(flex_id: int):
    """``Frame -> [H, W] bool``: the pixels showing flex ``flex_id``."""
    kind = int(mujoco.mjtObj.mjOBJ_FLEX)

    def mask(frame: Frame) -> np.ndarray:
        return (frame.objects[..., 1] == kind) & (frame.objects[..., 0] == flex_id)

    return mask


class DeformableTask(Task):
    """Bring a flex body to a goal shape; success = surface Chamfer distance below ``threshold``.

    Args:
        name: task name.
        body: the :class:`FlexBody`.
        texture: name of the scikit-image photo printed on the body.
        threshold: Chamfer threshold in metres.
        perturbation: how goals are generated.
        grasp: gripper settings.
        physics: engine settings.
        camera: the camera.
    """

    def __init__(self, name: str, body: FlexBody, texture: str, threshold: float, perturbation: Perturbation = Perturbation(),
                 grasp: GraspConfig = GraspConfig(), physics: Physics = Physics(), camera: Camera = Camera()):
        self.name, self.body, self.texture, self.threshold = name, body, texture, float(threshold)
        self.perturbation = perturbation
        self.grasp = GraspConfig(**{**grasp.__dict__, "min_height": body.radius})
        parts = SceneParts(body=body.xml(material=f"{body.name}_photo"), equality=connect_constraints(body),
                           materials={f"{body.name}_photo": photo(texture)}, physics=physics)
        self.world = World(parts, camera)
        flex_id = mujoco.mj_name2id(self.world.model, mujoco.mjtObj.mjOBJ_FLEX, body.name)
        self.world.object_mask = flex_mask(flex_id)
        m = self.world.model
        ids = [m.body(f"{body.name}_{i}").id for i in range(len(body.points))]
        self._ref = m.body_pos[ids].copy()  # [N, 3] vertex positions at qpos = 0 (children of the world body)
        self._qadr = m.jnt_qposadr[m.body_jntadr[ids]]  # [N] first of the three slide joints (x, y, z)
        self._vertadr = int(m.flex_vertadr[flex_id])

    def grip(self) -> VertexGrip:
        return VertexGrip(self.world, self.body, self.grasp)

    def vertices(self, state: np.ndarray) -> np.ndarray:
        """``[N, 3]`` flex vertex positions in ``state``."""
        self.world.restore(state)
        return self.world.data.flexvert_xpos[self._vertadr:self._vertadr + len(self.body.points)].copy()

    def surface(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices(state), self.body.faces

    def rest_state(self, points: np.ndarray) -> np.ndarray:
        """The state with the vertices at ``points`` [N, 3], at rest after settling."""
        w = self.world
        mujoco.mj_resetData(w.model, w.data)
        idx = self._qadr[:, None] + np.arange(3)  # [N, 3]
        w.data.qpos[idx] = np.asarray(points, np.float64) - self._ref
        mujoco.mj_forward(w.model, w.data)
        w.settle(min_time=0.3, max_time=2.0, speed=self.grasp.settle_speed)
        return w.state()

    def evaluate(self, state: np.ndarray, goal: np.ndarray) -> Evaluation:
        """Chamfer distance and mean per-vertex error to the goal; success when Chamfer < threshold."""
        a, b = self.vertices(state), self.vertices(goal)
        cd = mesh_chamfer(a, b, self.body.faces)
        return Evaluation(success=cd < self.threshold, errors={"chamfer": cd, "point": mean_point_error(a, b)})

    def random_action(self, state: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """A random visible object point and a horizontal displacement of it -> (pick, place), world frame."""
        obs = self.observe(state)
        ys, xs = np.nonzero(obs.mask)
        k = int(rng.integers(len(xs)))
        pick = transform(lift((xs[k], ys[k]), float(obs.depth[ys[k], xs[k]]), obs.intrinsics), obs.cam_to_world)
        ang = rng.uniform(0, 2 * np.pi)
        dist = rng.uniform(*self.perturbation.length)
        return pick, pick + dist * np.array([np.cos(ang), np.sin(ang), 0.0])

    def episode(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Start: the body at rest with a small random pose; goal: ``perturbation.count`` random pick-and-places later.

        Goals closer than ``min_factor * threshold`` (Chamfer) to the start or leaving the view are
        redrawn (deterministically, from the same generator); after ``attempts`` draws the in-view
        draw farthest from its start is used.
        """
        rng = np.random.default_rng([int(seed), sum(map(ord, self.name))])
        pert = self.perturbation
        best, best_cd = None, -1.0
        for _ in range(pert.attempts):
            start = self.rest_state(placed(self.body, tuple(rng.uniform(-pert.offset, pert.offset, 2)),
                                           float(rng.uniform(-pert.yaw, pert.yaw))))
            goal = start
            for _ in range(pert.count):
                pick, target = self.random_action(goal, rng)
                goal, _ = self.execute(goal, pick, target, grasp=replace(self.grasp, lift=pert.lift))
            if not (self.in_view(start) and self.in_view(goal)):
                continue
            cd = self.evaluate(start, goal).errors["chamfer"]
            if cd >= pert.min_factor * self.threshold:
                return start, goal
            if cd > best_cd:
                best, best_cd = (start, goal), cd
        if best is None:
            raise RuntimeError(f"{self.name}: no goal in view after {pert.attempts} attempts; relax the Perturbation settings")
        return best


CLOTH_MATERIAL = FlexMaterial(young=5e4, poisson=0.0, damping=0.001, thickness=0.001, edge_equality=True, friction=0.8,
                              selfcollide="auto")
PLUSH_MATERIAL = FlexMaterial(young=3e3, poisson=0.3, damping=0.005, edge_equality=False, friction=0.8, selfcollide="none")


def cloth_task(camera: Camera = Camera(), threshold: float = 0.01, n: int = 15) -> DeformableTask:
    """A 20 cm square cloth (``n`` x ``n`` vertices) printed with the ``astronaut`` photo; goals fold or drag it."""
    return DeformableTask("cloth", cloth_sheet(n=n, material=CLOTH_MATERIAL), "astronaut", threshold,
                          Perturbation(count=1, length=(0.06, 0.12), lift=0.08), GraspConfig(),
                          Physics(timestep=0.01, iterations=10, tolerance=1e-4), camera)


def plush_task(camera: Camera = Camera(), threshold: float = 0.01) -> DeformableTask:
    """A sloth-like plush printed with the ``chelsea`` (cat) photo; goals move its limbs and body."""
    return DeformableTask("plush", plush(mass=0.3, material=PLUSH_MATERIAL), "chelsea", threshold,
                          Perturbation(count=2, length=(0.05, 0.10), lift=0.04), GraspConfig(),
                          Physics(timestep=0.005, iterations=50, tolerance=1e-6), camera)
