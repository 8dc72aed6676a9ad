"""Observations, the oracle's flow against the rendered images, the benchmark runner and the CLI on small settings."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
from doduo.cli import main  # noqa: E402
from doduo.conventions import warp  # noqa: E402
from doduo.manipulation.bench import format_table, run_benchmark, run_episode  # noqa: E402
from doduo.manipulation.oracle import pixel_points, surface_coordinates  # noqa: E402
from doduo.manipulation.peg import PegTask  # noqa: E402
from doduo.manipulation.policy import CorrespondencePolicy  # noqa: E402
from doduo.manipulation.scene import Camera  # noqa: E402
from doduo.manipulation.tasks import cloth_task, plush_task  # noqa: E402


SMALL = Camera(size=(96, 96))


pytestmark = pytest.mark.usefixtures("gl_backend")  # tests/conftest.py: skips, saying why, without headless GL


@pytest.fixture(scope="module")
def cloth():
    return cloth_task(Camera(size=(128, 128)), n=12)


@pytest.fixture(scope="module")
def peg():
    return PegTask(camera=SMALL)


def test_rendered_depth_lies_on_the_engine_geometry(cloth, peg):
    """Object pixels back-projected with the rendered depth lie on the engine's surface mesh."""
    s = cloth.rest_state(cloth.body.points)
    obs = cloth.observe(s)
    assert obs.mask.sum() > 500 and not obs.mask[0].any()  # the cloth is in the middle of the view
    pts, _, _ = pixel_points(obs, obs.mask)
    v, faces = cloth.surface(s)
    _, _, dist = surface_coordinates(pts, v, faces)
    assert np.median(dist) < cloth.body.radius + 0.001  # the rendered sheet is the flex's triangles, thickened by its radius
    start, _ = peg.episode(0)
    obs = peg.observe(start)
    pts, _, _ = pixel_points(obs, obs.mask)
    v, faces = peg.surface(start)
    _, _, dist = surface_coordinates(pts, v, faces)
    assert obs.mask.sum() > 50 and np.quantile(dist, 0.9) < 0.002


def test_oracle_flow_warps_the_goal_onto_the_current_view(cloth):
    """A translated cloth: sampling the goal image at ``p + flow(p)`` reproduces the current image."""
    start = cloth.rest_state(cloth.body.points)
    goal = cloth.rest_state(cloth.body.points + [0.03, 0.02, 0.0])
    obs, goal_obs = cloth.observe(start), cloth.observe(goal)
    flow = cloth.oracle_flow(obs, start, goal)  # [H, W, 2]
    moved = np.linalg.norm(flow[obs.mask], axis=1)
    assert np.median(moved) > 5.0  # a motion of several pixels
    src = torch.from_numpy(goal_obs.rgb).permute(2, 0, 1)[None].float()
    warped = warp(src, torch.from_numpy(flow).permute(2, 0, 1)[None])[0].permute(1, 2, 0).numpy()  # [H, W, 3]
    inner = obs.mask & np.roll(obs.mask, 3, 0) & np.roll(obs.mask, -3, 0) & np.roll(obs.mask, 3, 1) & np.roll(obs.mask, -3, 1)
    err = np.abs(warped - obs.rgb.astype(np.float32))[inner].mean()
    base = np.abs(goal_obs.rgb.astype(np.float32) - obs.rgb.astype(np.float32))[inner].mean()
    assert err < 0.35 * base and err < 12.0


def test_episodes_are_seeded_and_deterministic(peg):
    a, b = peg.episode(3), peg.episode(3)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(peg.episode(4)[0], a[0])
    assert peg.evaluate(a[1], a[1]).success and not peg.evaluate(a[0], a[1]).success


def test_oracle_solves_and_zero_flow_stops_at_once(peg):
    import doduo

    r = run_episode(peg, None, seed=0, max_iters=3, model_name="oracle")
    assert r.success and r.iterations == 1 and r.final["position"] < peg.geometry.clearance
    z = run_episode(peg, CorrespondencePolicy(doduo.load("zero")), seed=0, max_iters=3, model_name="zero")
    assert not z.success and z.iterations == 0 and z.stopped  # no displacement: the stopping criterion fires
    again = run_episode(peg, None, seed=0, max_iters=3, model_name="oracle")
    assert again.final == r.final and again.steps == r.steps


def test_benchmark_runs_one_episode_per_task():
    cam = Camera(size=(64, 64))
    tasks = [cloth_task(cam), plush_task(cam), PegTask(camera=cam)]
    for t in tasks[:2]:
        t.perturbation = replace(t.perturbation, attempts=1)  # the first goal drawn (the suite's time budget)
    rep = run_benchmark(["oracle", "zero"], tasks, episodes=1, max_iters=1, size=64)
    assert rep["settings"]["engine"].startswith("MuJoCo ")
    for t in ("cloth", "plush", "peg"):
        o, z = rep["results"]["oracle"][t]["runs"][0], rep["results"]["zero"][t]["runs"][0]
        assert o["iterations"] == 1 and z["iterations"] == 0 and not z["success"]
        assert o["initial"] == z["initial"]  # the same seeded episode for both
        err = "position" if t == "peg" else "chamfer"
        assert o["final"][err] < o["initial"][err]  # one oracle action gets closer to the goal
    assert rep["results"]["oracle"]["peg"]["successes"] == 1
    table = format_table(rep)
    assert "| zero | 0/1 | 0/1 | 0/1 |" in table and "Peg Insertion" in table
    json.dumps(rep)  # serialisable


def test_cli_bench_writes_json_gif_and_mp4(tmp_path, capsys):
    out = tmp_path / "m.json"
    rc = main(["eval", "manipulation", "--task", "peg", "--episodes", "1", "--methods", "oracle", "--size", "64",
               "--max-iters", "2", "--json", str(out), "--gif-dir", str(tmp_path / "roll"), "--quiet"])
    assert rc == 0
    rep = json.loads(out.read_text())
    assert rep["settings"]["tasks"] == ["peg"] and rep["results"]["oracle"]["peg"]["successes"] == 1
    assert rep["settings"]["engine"].startswith("MuJoCo ")
    gifs, mp4s = list((tmp_path / "roll").glob("*.gif")), list((tmp_path / "roll").glob("*.mp4"))
    assert len(gifs) == 1 and gifs[0].stat().st_size > 1000 and len(mp4s) == 1 and mp4s[0].stat().st_size > 1000
    import av

    with av.open(str(mp4s[0])) as c:
        assert c.streams.video[0].codec_context.name == "h264" and sum(1 for _ in c.decode(video=0)) > 10
    captured = capsys.readouterr().out
    assert "| oracle | 1/1 |" in captured and "MuJoCo" in captured
    assert main(["eval", "manipulation", "--task", "towel", "--methods", "oracle"]) == 1


@pytest.mark.slow
def test_oracle_solves_the_deformable_tasks():
    rep = run_benchmark(["oracle"], ["cloth", "plush"], episodes=2, max_iters=5, size=128)
    for t in ("cloth", "plush"):
        runs = rep["results"]["oracle"][t]["runs"]
        assert all(r["final"]["chamfer"] < r["initial"]["chamfer"] for r in runs)
