"""doduo.sim: the MuJoCo offscreen renderer in doduo's camera convention (depth, segmentation, poses)."""
from __future__ import annotations

import numpy as np
import pytest

sim = pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
from doduo.camera import depth_to_points, look_at, project, transform  # noqa: E402
from doduo.sim import backend as backend_mod  # noqa: E402

mujoco = sim.mujoco
H, W = 120, 160


pytestmark = pytest.mark.usefixtures("gl_backend")  # tests/conftest.py: skips, saying why, without headless GL


def _scene(sensor_camera: bool = False):
    """Floor plane z = 0, a box whose front face is the plane y = -0.3, three small spheres, a look-at camera."""
    spec = mujoco.MjSpec()
    sim.set_offscreen_size(spec, H, W)
    spec.worldbody.add_light(pos=[0.3, -1.0, 3.0], dir=[0.0, 0.3, -1.0])
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.01])
    spec.worldbody.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.25, 0.1, 0.2], pos=[-0.1, -0.2, 0.2])
    for i, p in enumerate([[0.35, -0.3, 0.3], [-0.35, 0.2, 0.55], [0.1, -0.6, 0.05]]):
        spec.worldbody.add_body(name=f"ball{i}", pos=p).add_geom(name=f"ball{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.03, 0, 0])
    cam = sim.add_look_at_camera(spec.worldbody, "front", [0.4, -1.8, 1.0], [0.0, 0.0, 0.25], fovy_deg=50)
    if sensor_camera:  # unequal focal lengths and an off-centre principal point
        cam.sensor_size, cam.resolution = [0.004, 0.003], [W, H]
        cam.focal_pixel, cam.principal_pixel = [150, 140], [12, -7]
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@pytest.fixture(scope="module")
def rendered():
    model, data = _scene()
    with sim.Renderer(model, H, W) as r:
        frame = r.render(data, "front")
    return model, data, frame


def test_frame_types_and_background(rendered):
    model, _, f = rendered
    assert f.rgb.shape == (H, W, 3) and f.rgb.dtype == np.uint8
    assert f.depth.shape == (H, W) and f.depth.dtype == np.float32
    assert f.seg.shape == (H, W) and f.seg.dtype == np.int32
    assert f.cam_to_world.shape == (4, 4)
    empty = f.seg < 0  # the sky above the horizon: no geometry, depth 0
    assert 0.05 < empty.mean() < 0.6
    assert np.all(f.depth[empty] == 0) and np.all(f.depth[~empty] > 0)
    assert set(np.unique(f.seg[~empty])) <= set(range(model.ngeom))


def test_fovy_camera_intrinsics(rendered):
    fx, fy, cx, cy = rendered[2].intrinsics
    assert fx == pytest.approx(H / 2 / np.tan(np.radians(25)), rel=1e-5) and fy == pytest.approx(fx, rel=1e-6)
    assert (cx, cy) == pytest.approx(((W - 1) / 2, (H - 1) / 2), abs=1e-4)


def test_pose_matches_engine_and_look_at(rendered):
    model, data, f = rendered
    cam = model.camera("front").id
    R = data.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])  # MuJoCo (y up, -z forward) -> doduo axes
    np.testing.assert_allclose(f.cam_to_world[:3, :3], R, atol=1e-6)
    np.testing.assert_allclose(f.cam_to_world[:3, 3], data.cam_xpos[cam], atol=1e-6)
    np.testing.assert_allclose(f.world_to_camera, look_at([0.4, -1.8, 1.0], [0.0, 0.0, 0.25]), atol=1e-6)


def test_depth_backprojects_onto_floor_and_box_face(rendered):
    model, _, f = rendered
    world = transform(depth_to_points(f.depth.astype(np.float64), f.intrinsics), f.cam_to_world)  # [H, W, 3]
    floor = world[f.seg == model.geom("floor").id]
    assert len(floor) > 2000
    assert np.abs(floor[:, 2]).max() < 1e-4  # the plane z = 0
    box = world[f.seg == model.geom("box").id]
    front = box[np.abs(box[:, 1] + 0.3) < 1e-3]  # the face facing the camera: y = -0.2 - 0.1
    assert len(front) > 0.5 * len(box)
    assert np.all(np.abs(front[:, 0] + 0.1) <= 0.25 + 2e-3) and np.all(np.abs(front[:, 2] - 0.2) <= 0.2 + 2e-3)


@pytest.mark.parametrize("sensor_camera", [False, True])
def test_projected_bodies_land_on_their_segmentation(sensor_camera):
    model, data = _scene(sensor_camera)
    with sim.Renderer(model, H, W) as r:
        f = r.render(data, 0)
    if sensor_camera:
        fx, fy, cx, cy = f.intrinsics
        assert (fx, fy) == pytest.approx((150, 140), rel=1e-5) and (cx, cy) != pytest.approx(((W - 1) / 2, (H - 1) / 2), abs=1)
    for i in range(3):
        g = model.geom(f"ball{i}").id
        ys, xs = np.nonzero(f.seg == g)
        assert len(xs) > 10
        uv = project(transform(data.geom_xpos[g], f.world_to_camera), f.intrinsics)
        np.testing.assert_allclose(uv, [xs.mean(), ys.mean()], atol=0.35)  # a sphere's centroid = its centre's projection
        pts = transform(depth_to_points(f.depth.astype(np.float64), f.intrinsics), f.cam_to_world)[f.seg == g]
        np.testing.assert_allclose(np.linalg.norm(pts - data.geom_xpos[g], axis=1), 0.03, atol=1.5e-3)  # on the sphere


def test_photo_material_is_upright_on_a_box_face():
    spec = mujoco.MjSpec()
    sim.set_offscreen_size(spec, H, W)
    spec.visual.headlight.ambient = [1.0, 1.0, 1.0]
    spec.visual.headlight.diffuse = [0.0, 0.0, 0.0]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    img = np.zeros((32, 48, 3), np.uint8)
    img[:16, :24], img[:16, 24:], img[16:] = (220, 30, 30), (30, 220, 30), (30, 30, 220)  # top: red | green, bottom: blue
    sim.add_photo_material(spec, "photo", img, specular=0.0)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.05, 0.2], material="photo")
    sim.add_look_at_camera(spec.worldbody, "c", [0.0, -1.0, 0.0], [0.0, 0.0, 0.0], fovy_deg=20)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with sim.Renderer(model, H, W) as r:
        rgb = r.render(data, "c").rgb.astype(int)
    top_left, top_right, bottom = rgb[H // 2 - 10, W // 2 - 10], rgb[H // 2 - 10, W // 2 + 10], rgb[H // 2 + 10, W // 2]
    assert top_left.argmax() == 0 and top_right.argmax() == 1 and bottom.argmax() == 2


def test_renderer_errors(rendered):
    model, data, _ = rendered
    with pytest.raises(ValueError, match="offscreen buffer"):
        sim.Renderer(model, 4 * H, 8 * W)
    with sim.Renderer(model, H, W) as r:
        with pytest.raises(ValueError, match="no camera 'side'"):
            r.render(data, "side")
        with pytest.raises(ValueError, match="out of range"):
            r.render(data, 3)
    r.close()
    with pytest.raises(RuntimeError, match="after close"):
        r.render(data, 0)


def test_backend_error_says_why(monkeypatch):
    assert "MUJOCO_GL" in (backend_mod.probe_backend("not-a-backend") or "")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setattr(backend_mod, "probe_backend", lambda name: "libEGL.so.1: cannot open shared object file")
    with pytest.raises(sim.BackendError, match="egl: libEGL.so.1: cannot open"):
        backend_mod.select_backend()
