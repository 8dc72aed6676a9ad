"""Rendered RGB-D pairs of articulated objects in MuJoCo with ground truth read from the engine.

Each sample: one object (:mod:`.objects`) on a photo-textured floor in front of a photo-textured
wall, a random static camera looking at its front, two joint states. MuJoCo (:mod:`doduo.sim`)
renders RGB, z-depth and geom segmentation of both states; the ground truth comes from the engine:
the joint's world axis and anchor (``data.xaxis``, ``data.xanchor``), the state change (``qpos``),
the moving part's pixels (its geoms in the segmentation) and the part's rigid motion (its body
pose before and after). Everything is drawn from ``numpy.random.default_rng(seed)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..camera import depth_to_points, invert, project, transform
from ..sim import Renderer, add_look_at_camera, add_photo_material, engine_version, fovy_for_intrinsics, mujoco, set_offscreen_size
from .joints import Joint
from .objects import OBJECTS, ArticulatedObject, random_texture

# per kind: joint-state change between the frames, camera elevation (deg), distance / radius
DELTA = {"cabinet": np.radians([20, 45]), "laptop": np.radians([15, 40]), "drawer": (0.08, 0.2)}
ELEVATION = {"cabinet": (10, 35), "laptop": (25, 55), "drawer": (15, 40)}
DISTANCE = {"cabinet": (1.7, 2.3), "laptop": (1.8, 2.4), "drawer": (1.7, 2.3)}
CAMERA = "view"
BACKGROUND = (0.35, 0.35, 0.35)  # flat grey sky where neither floor nor wall is seen


@dataclass
class ArticulationSample:
    """One benchmark pair.

    Attributes:
        kind: object kind (``cabinet``, ``laptop``, ``drawer``).
        src_rgb, dst_rgb: ``[H, W, 3]`` uint8.
        src_depth, dst_depth: ``[H, W]`` float32 z-depth in metres (0 = no surface).
        intrinsics: ``(fx, fy, cx, cy)``.
        mask: ``[H, W]`` bool, moving part in the source image (its geoms in the segmentation).
        joint: true joint motion from source to target, source camera frame (``state > 0``), from the
            engine's joint axis, anchor and state change.
        world_to_camera: ``[4, 4]`` camera pose (object frame = world frame).
        part_motion: ``[4, 4]`` the part's rigid motion from source to target in the camera frame,
            from the engine's body poses (equals ``joint.matrix()``).
        states: the joint's ``qpos`` in the source and the target frame.
        engine: the engine and its version, e.g. ``"MuJoCo 4.0.1"``.
    """

    kind: str
    src_rgb: np.ndarray
    dst_rgb: np.ndarray
    src_depth: np.ndarray
    dst_depth: np.ndarray
    intrinsics: tuple
    mask: np.ndarray
    joint: Joint
    world_to_camera: np.ndarray
    part_motion: np.ndarray
    states: tuple
    engine: str


def _environment(spec: "mujoco.MjSpec", rng: np.random.Generator, flat_light: bool = False) -> None:
    """Floor (z = 0) and wall (x-z plane at y = 1.2) with photo textures, a grey sky, a random
    directional light fixed in the world (with shadows) and a dim headlight; ``flat_light``: the
    light is switched off and the headlight is pure ambient (every surface shows its texture colour)."""
    add_photo_material(spec, "floor", random_texture(rng, 256))
    add_photo_material(spec, "wall", random_texture(rng, 256))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.1], pos=[0, 0, -0.002], material="floor")
    spec.worldbody.add_geom(name="wall", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 1.5, 0.1], pos=[0, 1.2, 1.5],
                            quat=[np.sqrt(0.5), np.sqrt(0.5), 0, 0], material="wall")  # normal -y, towards the object
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
                     rgb1=list(BACKGROUND), rgb2=list(BACKGROUND), width=8, height=8)
    to_light = np.array([rng.uniform(-0.5, 0.5), -rng.uniform(0.3, 1.0), rng.uniform(0.5, 1.0)])
    to_light /= np.linalg.norm(to_light)
    spec.worldbody.add_light(type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=list(3.0 * to_light), dir=list(-to_light),
                             diffuse=[0.6, 0.6, 0.6], specular=[0.1, 0.1, 0.1], castshadow=True, active=not flat_light)
    head = spec.visual.headlight
    head.ambient, head.diffuse, head.specular = [0.4, 0.4, 0.4], [0.15, 0.15, 0.15], [0.0, 0.0, 0.0]
    if flat_light:
        head.ambient, head.diffuse = [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]
    spec.visual.quality.shadowsize = 2048


def _camera(spec: "mujoco.MjSpec", obj: ArticulatedObject, rng: np.random.Generator, size: Sequence[int], fov_deg: float) -> None:
    """A look-at camera at the object's front: azimuth -55..55 deg, per-kind elevation and distance,
    horizontal field of view ``fov_deg`` (square pixels)."""
    az = np.radians(rng.uniform(-55, 55))
    el = np.radians(rng.uniform(*ELEVATION[obj.name]))
    dist = obj.radius * rng.uniform(*DISTANCE[obj.name])
    eye = obj.centre + dist * np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    fx = 0.5 * size[1] / np.tan(np.radians(fov_deg) / 2)
    add_look_at_camera(spec.worldbody, CAMERA, eye, obj.centre + rng.normal(0, 0.02, 3), fovy_for_intrinsics(fx, size[0]))


def _states(obj: ArticulatedObject, rng: np.random.Generator) -> tuple[float, float]:
    lo, hi = obj.state_range
    delta = rng.uniform(*DELTA[obj.name])
    s0 = rng.uniform(lo, hi - delta)
    return (s0, s0 + delta) if rng.random() < 0.5 else (s0 + delta, s0)


def build_scene(kind: str, rng: np.random.Generator, size: Sequence[int] = (256, 256), fov_deg: float = 55.0,
                flat_light: bool = False) -> tuple["mujoco.MjSpec", ArticulatedObject]:
    """The MJCF spec of one benchmark scene (object, floor, wall, light, camera ``"view"``) and its
    object; ``flat_light``: unshaded texture colours (for checks that compare pixels across frames)."""
    if kind not in OBJECTS:
        raise ValueError(f"unknown object kind {kind!r}; choose one of {', '.join(OBJECTS)}")
    spec = mujoco.MjSpec()
    spec.modelname = f"articulation_{kind}"
    set_offscreen_size(spec, *size)
    obj = OBJECTS[kind](spec, rng)
    _environment(spec, rng, flat_light)
    _camera(spec, obj, rng, size, fov_deg)
    return spec, obj


def _body_pose(data: "mujoco.MjData", body: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = data.xmat[body].reshape(3, 3), data.xpos[body]
    return T


def render_states(model: "mujoco.MjModel", obj: ArticulatedObject, states: Sequence[float], size: Sequence[int]) -> tuple:
    """Render camera ``"view"`` at each joint state -> (frames, part body poses ``[4, 4]`` in the world,
    joint anchor ``[3]`` and axis ``[3]`` in the world at the first state)."""
    data = mujoco.MjData(model)
    jnt, part = model.joint(obj.joint).id, model.body(obj.part).id
    frames, poses = [], []
    with Renderer(model, int(size[0]), int(size[1])) as r:
        for s in states:
            data.qpos[model.jnt_qposadr[jnt]] = s
            mujoco.mj_forward(model, data)
            if not frames:
                anchor, axis = data.xanchor[jnt].copy(), data.xaxis[jnt].copy()
            frames.append(r.render(data, CAMERA))
            poses.append(_body_pose(data, part))
    return frames, poses, anchor, axis


def make_sample(kind: str, rng: np.random.Generator, size: Sequence[int] = (256, 256), fov_deg: float = 55.0,
                min_area: float = 0.015, min_visible: float = 0.7, max_tries: int = 50) -> ArticulationSample:
    """Render one pair of ``kind`` (see :data:`doduo.articulation.objects.OBJECTS`) at image ``size=(H, W)``.

    Draws are repeated until the moving part covers at least ``min_area`` of the source image and
    at least ``min_visible`` of its source pixels stay visible in the target (see :func:`visibility`).
    """
    for _ in range(max_tries):
        sample = _draw(kind, rng, size, fov_deg)
        if sample.mask.mean() >= min_area and visibility(sample)[sample.mask].mean() >= min_visible:
            return sample
    raise RuntimeError(f"no valid {kind} sample in {max_tries} draws; relax min_area / min_visible")


def _draw(kind: str, rng: np.random.Generator, size: Sequence[int], fov_deg: float) -> ArticulationSample:
    spec, obj = build_scene(kind, rng, size, fov_deg)
    return render_sample(spec, obj, _states(obj, rng), size)


def render_sample(spec: "mujoco.MjSpec", obj: ArticulatedObject, states: Sequence[float], size: Sequence[int]) -> ArticulationSample:
    """Compile a scene of :func:`build_scene`, render it at the joint ``states`` (source, target) and
    read the ground truth from the engine."""
    s0, s1 = float(states[0]), float(states[1])
    model = spec.compile()
    (a, b), (pose0, pose1), anchor, axis = render_states(model, obj, (s0, s1), size)
    T = a.world_to_camera  # [4, 4] world -> camera
    part_geoms = np.flatnonzero(model.geom_bodyid == model.body(obj.part).id)
    delta = s1 - s0
    joint = Joint(obj.joint_type, T[:3, :3] @ axis * np.sign(delta), transform(anchor, T), abs(delta))
    motion = T @ pose1 @ invert(pose0) @ invert(T)  # [4, 4] camera-frame motion of the part
    return ArticulationSample(obj.name, a.rgb, b.rgb, a.depth, b.depth, a.intrinsics, np.isin(a.seg, part_geoms), joint, T,
                              motion, (s0, s1), engine_version())


def make_samples(n: int, seed: int = 0, size: Sequence[int] = (256, 256), kinds: Sequence[str] = tuple(OBJECTS)) -> list:
    """``n`` samples cycling through ``kinds``, reproducible from ``seed``."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    return [make_sample(kinds[i % len(kinds)], rng, size) for i in range(n)]


def _moved_part_pixels(sample: ArticulationSample) -> tuple[np.ndarray, np.ndarray]:
    """Source points of the moving part moved by the engine's part motion -> (points ``[N, 3]``, pixels ``[N, 2]``)."""
    pts = depth_to_points(sample.src_depth.astype(np.float64), sample.intrinsics)[sample.mask]  # [N, 3]
    moved = transform(pts, sample.part_motion)
    return moved, project(moved, sample.intrinsics)


def visibility(sample: ArticulationSample, tol: float = 0.004) -> np.ndarray:
    """``[H, W]`` bool: source pixels of the moving part whose true target point is visible in the
    target frame (inside the image, target depth within ``tol`` metres of the moved point's depth)."""
    h, w = sample.src_depth.shape
    moved, uv = _moved_part_pixels(sample)
    pix = np.rint(np.nan_to_num(uv, nan=-1.0)).astype(np.int64)  # [N, 2]
    inside = (pix[:, 0] >= 0) & (pix[:, 0] < w) & (pix[:, 1] >= 0) & (pix[:, 1] < h) & (moved[:, 2] > 0)
    ok = np.zeros(len(moved), bool)
    z = sample.dst_depth[pix[inside, 1], pix[inside, 0]]
    ok[inside] = np.abs(z - moved[inside, 2]) < tol
    out = np.zeros((h, w), bool)
    out[sample.mask] = ok
    return out


def true_flow(sample: ArticulationSample) -> np.ndarray:
    """Ground-truth flow ``[2, H, W]`` of the source pixels (x, y): the moving part's pixels follow the
    engine's part motion, everything else is static (the camera does not move). Occlusion is not modelled."""
    h, w = sample.src_depth.shape
    ys, xs = np.mgrid[0:h, 0:w]
    grid = np.stack([xs, ys], -1).astype(np.float64)  # [H, W, 2]
    target = grid.copy()
    target[sample.mask] = _moved_part_pixels(sample)[1]
    return np.moveaxis(target - grid, -1, 0)  # [2, H, W]
