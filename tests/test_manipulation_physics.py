"""The MuJoCo scenes: they compile, stepping is deterministic, grasps follow the gripper, the peg meets the walls."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
from doduo.manipulation.bodies import cloth_sheet, plush  # noqa: E402
from doduo.manipulation.grasp import gripper_path, pick_and_place  # noqa: E402
from doduo.manipulation.peg import PegTask  # noqa: E402
from doduo.manipulation.scene import Camera  # noqa: E402
from doduo.manipulation.tasks import cloth_task, plush_task  # noqa: E402
from doduo.sim import mujoco  # noqa: E402

SMALL = Camera(size=(64, 64))


@pytest.fixture(scope="module")
def cloth():
    return cloth_task(SMALL, n=10)


@pytest.fixture(scope="module")
def peg():
    return PegTask(camera=SMALL)


def test_scene_builders_compile(cloth, peg):
    m = cloth.world.model
    assert m.nflex == 1 and m.nflexvert == 100 and m.flex_dim[0] == 2 and m.nv == 300  # 3 slide joints per vertex
    assert m.nmocap == 1 and m.ncam == 1
    p = plush_task(SMALL).world.model
    body = plush()
    assert p.flex_dim[0] == 3 and p.nflexvert == len(body.points) and p.flex_elemnum[0] == len(body.elements)
    assert peg.world.model.nv == 6 and peg.world.model.ngeom == 1 + 1 + 4 + 1  # table, gripper tip, 4 walls, peg


def test_plush_mesh_is_a_closed_positive_volume():
    body = plush()
    p = body.points[body.elements]  # [E, 4, 3]
    vol = np.einsum("ed,ed->e", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) / 6
    assert (vol > 0).all()
    edges = np.sort(np.concatenate([body.faces[:, [0, 1]], body.faces[:, [1, 2]], body.faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts % 2 == 0).all()  # every surface edge borders an even number of triangles: a closed surface
    f = body.points[body.faces]
    outward = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    assert (outward[:, 2][f[:, :, 2].min(1) > body.points[:, 2].min() + 0.005] > 0).mean() > 0.9  # top faces point up


def test_rest_state_lies_on_the_table(cloth):
    s = cloth.rest_state(cloth.body.points)
    v = cloth.vertices(s)
    np.testing.assert_allclose(v[:, :2], cloth.body.points[:, :2], atol=1e-3)
    assert np.abs(v[:, 2] - cloth.body.radius).max() < 1e-3


def test_one_step_is_deterministic(cloth):
    s = cloth.rest_state(cloth.body.points)
    w = cloth.world
    runs = []
    for _ in range(2):
        w.restore(s)
        w.data.qvel[:] = np.random.default_rng(7).normal(0, 0.05, w.model.nv)  # the same seeded kick
        w.step()
        runs.append(w.state())
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], s)


def test_grasped_corner_follows_the_gripper(cloth):
    s = cloth.rest_state(cloth.body.points)
    w = cloth.world
    w.restore(s)
    corner = 0  # at (-0.1, 0.1)
    v = cloth.vertices(s)
    grip = cloth.grip()
    w.data.mocap_pos[w.gripper] = v[corner]
    mujoco.mj_forward(w.model, w.data)
    assert grip.attach(w, v[corner]) and grip.grasped == corner and corner in grip.pinch
    for k in range(60):  # up 6 cm, then 6 cm to the right, at 0.2 m/s
        w.data.mocap_pos[w.gripper] += [0.0, 0.0, 0.002] if k < 30 else [0.002, 0.0, 0.0]
        w.step()
    w.step(20)  # hold still
    assert np.linalg.norm(grip.held_point(w) - w.data.mocap_pos[w.gripper]) < 0.01
    assert grip.held_point(w)[2] > 0.05 and cloth.vertices(w.state())[-1, 2] < 0.01  # the far corner stays down


def test_pick_and_place_moves_the_grasped_point(cloth):
    s = cloth.rest_state(cloth.body.points)
    corner = 0
    v = cloth.vertices(s)
    target = np.array([0.0, 0.0, 0.0])  # fold the corner onto the middle
    new, out = cloth.execute(s, v[corner], target)
    assert out.grasped
    moved = cloth.vertices(new)
    assert np.linalg.norm(moved[corner, :2] - target[:2]) < 0.02  # folded onto the middle
    assert moved[corner, 2] > 2 * cloth.body.radius  # lying on the lower layer, not through it
    miss, out = cloth.execute(s, [0.3, 0.3, 0.0], target)
    assert not out.grasped and np.array_equal(miss, s)
    with pytest.raises(ValueError, match="finite"):
        cloth.execute(s, [np.nan, 0, 0], target)


def test_peg_collides_with_the_slot_walls(peg):
    g = peg.geometry
    start = peg.rest_state((0.1, 0.0))
    pos, _ = peg.pose(start)
    top = pos + [0.0, 0.0, 0.5 * g.peg_height]
    centre = np.array([*g.centre, g.peg_height])  # the top face of a peg standing in the slot
    goal = peg.rest_state(g.centre)
    inserted, out = peg.execute(start, top, centre)
    assert out.grasped and peg.evaluate(inserted, goal).success
    assert peg.pose(inserted)[0][2] == pytest.approx(0.5 * g.peg_height, abs=1e-3)  # on the table inside the slot
    off = centre + [g.clearance + 0.006, 0.0, 0.0]  # 1 cm off the centre: the peg meets the wall's top
    jammed, out = peg.execute(start, top, off)
    pos, _ = peg.pose(jammed)
    assert out.grasped and not peg.evaluate(jammed, goal).success
    corners, _ = peg.surface(jammed)
    m = peg.world.model
    assert pos[2] - 0.5 * g.peg_height > 0.0  # not down on the table: it rests on (or leans against) the rim
    for i in range(4):  # no corner of the peg inside a wall (2 mm of contact softness allowed)
        gid = m.geom(f"wall{i}").id
        inside = (np.abs(corners - m.geom_pos[gid]) < m.geom_size[gid] - 0.002).all(1)
        assert not inside.any()


def test_gripper_path_goes_up_across_and_down():
    path = gripper_path(np.array([0.0, 0.0, 0.01]), np.array([0.1, 0.0, 0.02]), lift=0.05, step_len=0.005)
    np.testing.assert_allclose(path[-1], [0.1, 0.0, 0.02])
    assert path[:, 2].max() == pytest.approx(0.07)
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).max() <= 0.005 + 1e-9


def test_cloth_sheet_rejects_bad_sizes():
    with pytest.raises(ValueError, match="n >= 2"):
        cloth_sheet(n=1)


def test_pick_and_place_requires_a_grip(peg):
    with pytest.raises(ValueError, match="finite 3D point"):
        pick_and_place(peg.world, peg.grip(), [0.0, 0.0], [0.0, 0.0, 0.0])
