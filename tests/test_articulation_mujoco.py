"""The MuJoCo scenes of the benchmark for articulation: builders, ground truth from the engine, depth on the
engine's geometry, the oracle flow against the rendered images, the benchmark end to end."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

sim = pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
from doduo.articulation.objects import OBJECTS  # noqa: E402
from doduo.articulation.rendered_pairs import build_scene, make_samples, render_sample, true_flow, visibility  # noqa: E402
from doduo.cli import main  # noqa: E402
from doduo.conventions import warp  # noqa: E402
from doduo.camera import depth_to_points, invert, transform  # noqa: E402

mujoco = sim.mujoco
SIZE = (96, 96)


pytestmark = pytest.mark.usefixtures("gl_backend")  # tests/conftest.py: skips, saying why, without headless GL


@pytest.fixture(scope="module")
def samples():
    return make_samples(3, seed=3, size=SIZE)  # cabinet, laptop, drawer


@pytest.mark.parametrize("kind", list(OBJECTS))
def test_scene_builders_compile_with_one_joint(kind):
    spec, obj = build_scene(kind, np.random.default_rng(0), SIZE)
    model = spec.compile()
    assert model.njnt == 1 and model.nq == 1 and model.ncam == 1
    want = mujoco.mjtJoint.mjJNT_HINGE if obj.joint_type == "revolute" else mujoco.mjtJoint.mjJNT_SLIDE
    assert model.jnt_type[model.joint(obj.joint).id] == want
    assert model.body(obj.part).parentid[0] == model.body(obj.base).id
    assert np.sum(model.geom_bodyid == model.body(obj.part).id) >= 1
    assert model.ntex >= 3 and model.vis.global_.offwidth >= SIZE[1]


def test_ground_truth_is_the_engines_joint(samples):
    for s in samples:
        assert s.engine.startswith("MuJoCo ")
        np.testing.assert_allclose(s.joint.matrix(), s.part_motion, atol=1e-9)  # joint axis/anchor/qpos == body motion
        unit = np.radians(1) if s.joint.type == "revolute" else 0.01
        assert s.joint.state == pytest.approx(abs(s.states[1] - s.states[0])) and s.joint.state > 5 * unit
        world_axis = invert(s.world_to_camera)[:3, :3] @ s.joint.axis
        expected = {"cabinet": [0, 0, 1], "laptop": [1, 0, 0], "drawer": [0, 1, 0]}[s.kind]  # up to the sign of the motion
        np.testing.assert_allclose(np.abs(world_axis), expected, atol=1e-9)


def _box_distance(points: np.ndarray, model, data, geoms) -> np.ndarray:
    """Distance ``[N]`` of world points to the surface of the nearest of the given box geoms."""
    out = np.full(len(points), np.inf)
    for g in geoms:
        q = (points - data.geom_xpos[g]) @ data.geom_xmat[g].reshape(3, 3)  # [N, 3] in the geom frame
        e = np.abs(q) - model.geom_size[g]
        d = np.linalg.norm(np.maximum(e, 0), axis=1) + np.minimum(e.max(1), 0)  # signed box distance
        out = np.minimum(out, np.abs(d))
    return out


@pytest.mark.parametrize("kind", list(OBJECTS))
def test_depth_backprojects_onto_the_engine_geometry(kind):
    spec, obj = build_scene(kind, np.random.default_rng(1), (128, 128))
    model = spec.compile()
    data = mujoco.MjData(model)
    lo, hi = obj.state_range
    data.qpos[0] = 0.5 * (lo + hi)
    mujoco.mj_forward(model, data)
    with sim.Renderer(model, 128, 128) as r:
        f = r.render(data, "view")
    world = transform(depth_to_points(f.depth.astype(np.float64), f.intrinsics), f.cam_to_world)  # [H, W, 3]
    boxes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_BOX)
    on_object = np.isin(f.seg, boxes)
    assert on_object.mean() > 0.02
    dist = _box_distance(world[on_object], model, data, boxes)
    assert np.median(dist) < 2e-4 and np.quantile(dist, 0.99) < 2e-3  # on the box surfaces (silhouettes mix depths)
    floor = world[f.seg == model.geom("floor").id]
    np.testing.assert_allclose(floor[:, 2], -0.002, atol=5e-4)


@pytest.mark.parametrize("kind", list(OBJECTS))
def test_oracle_flow_warps_target_onto_source(kind):
    rng = np.random.default_rng(0)
    spec, obj = build_scene(kind, rng, (128, 128), flat_light=True)  # unshaded: colours do not change with the part's pose
    lo, hi = obj.state_range
    s = render_sample(spec, obj, (lo + 0.35 * (hi - lo), lo + 0.6 * (hi - lo)), (128, 128))
    flow = true_flow(s)  # [2, H, W]
    dst = torch.from_numpy(s.dst_rgb).permute(2, 0, 1)[None].float()
    warped = warp(dst, torch.from_numpy(flow)[None].float())[0].permute(1, 2, 0).numpy()  # [H, W, 3]
    inner = torch.nn.functional.max_pool2d(torch.from_numpy(~s.mask)[None, None].float(), 5, 1, 2)[0, 0].numpy() == 0
    check = inner & visibility(s)  # part pixels away from its silhouette whose target is visible
    assert check.sum() > 100
    src = s.src_rgb.astype(np.float64)
    err = np.abs(warped - src)[check].mean()
    unwarped = np.abs(s.dst_rgb - src)[check].mean()
    assert err < 6.0 and err < 0.3 * unwarped, (err, unwarped)
    moved = np.linalg.norm(flow, axis=0)[check]
    assert moved.mean() > 2.0  # the part really moved in the image


def test_benchmark_end_to_end_names_the_engine_and_merges(tmp_path, capsys):
    report, md = tmp_path / "bench.json", tmp_path / "bench.md"
    base = ["eval", "articulation", "--n", "2", "--size", "96", "--seed", "4"]
    assert main(base + ["--methods", "oracle", "zero", "--json", str(report), "--markdown", str(md)]) == 0
    out = json.loads(report.read_text())
    assert out["engine"]["engine"] == sim.engine_version() and out["settings"]["n"] == 2
    assert out["summaries"]["oracle"]["revolute"]["angle"] < 0.5 and out["summaries"]["zero"]["revolute"]["angle"] > 5
    assert md.read_text().startswith(f"Scenes: {sim.engine_version()}")
    assert main(base + ["--methods", "dis", "--merge", str(report), "--json", str(report), "--markdown", str(md)]) == 0
    merged = json.loads(report.read_text())
    assert list(merged["summaries"]) == ["oracle", "zero", "dis"]
    assert merged["rows"]["oracle"] == out["rows"]["oracle"]
    assert "| dis |" in md.read_text() and "| oracle |" in md.read_text()
    capsys.readouterr()
    assert main(["eval", "articulation", "--n", "3", "--size", "96", "--methods", "zero", "--merge", str(report)]) != 0
    assert "n 2 vs 3" in capsys.readouterr().err


def test_render_command_writes_engine_ground_truth(tmp_path):
    assert main(["articulation", "render", str(tmp_path), "--n", "1", "--size", "64"]) == 0
    gt = json.loads((tmp_path / "000_cabinet" / "gt.json").read_text())
    assert gt["engine"] == sim.engine_version() and len(gt["states"]) == 2
    assert gt["joint"]["type"] == "revolute" and gt["joint"]["state"] > 0


@pytest.mark.slow
def test_recorded_oracle_figures_reproduce():
    """benchmarks/articulation/bench.json's oracle rows come back from the same settings (30 pairs, about a minute)."""
    from pathlib import Path

    from doduo.articulation.benchmark import run_benchmark

    recorded = json.loads((Path(__file__).parents[1] / "benchmarks" / "articulation" / "bench.json").read_text())
    st = recorded["settings"]
    summaries, _ = run_benchmark(["oracle"], n=st["n"], seed=st["seed"], size=st["size"], joint=st["joint"],
                                 stride=st["stride"], threshold=st["threshold"], auto_mask=st["auto_mask"])
    for group in ("revolute", "prismatic", "cabinet", "laptop", "drawer"):
        got, want = summaries["oracle"][group], recorded["summaries"]["oracle"][group]
        assert got["n"] == want["n"]
        for key in ("angle", "state", "dist"):
            assert got[key] == pytest.approx(want[key], abs=0.01), (group, key)
