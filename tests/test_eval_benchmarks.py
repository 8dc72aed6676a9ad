"""Offline benchmarks: ground-truth sanity (Castle, Motorcycle, stress set) and the CLI in quick mode."""
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from doduo.baselines.simple import ZeroFlow
from doduo.cli import main
from doduo.eval.castle import DEFAULT_ROOT, castle_tapvid
from doduo.eval.pairs import epe_scores
from doduo.eval.stereo import evaluate_motorcycle
from doduo.eval.stress import make_stress_set

needs_castle = pytest.mark.skipif(not Path(DEFAULT_ROOT).is_dir(), reason="Debian visp-images-data not installed")


@needs_castle
def test_castle_ground_truth_is_photometrically_consistent():
    e = castle_tapvid(num_points=200, frames=[1, 5, 10, 20, 40], seed=1)
    video, pts, occ = e["video"][..., 0].astype(float), e["points"], e["occluded"]
    assert video.shape == (5, 480, 640) and pts.shape == (200, 5, 2)
    assert not occ[:, 0].any()  # queries are on visible surface pixels of the first frame
    px = pts * np.array([640, 480]) - 0.5  # normalized -> pixel centres
    q = map_coordinates(video[0], [px[:, 0, 1], px[:, 0, 0]], order=1)
    for t in (1, 2, 3, 4):
        vis = ~occ[:, t]
        assert vis.mean() > 0.4
        val = map_coordinates(video[t], [px[vis, t, 1], px[vis, t, 0]], order=1)
        # rendered shading changes with the view, true correspondences keep their intensity (without the depth-camera offset: 23 at frame 40)
        assert np.median(np.abs(val - q[vis])) < 5, t
    # large motion over the sequence: this is a long-range benchmark
    assert np.median(np.linalg.norm(px[:, -1] - px[:, 0], axis=-1)[~occ[:, -1]]) > 50


def test_motorcycle_zero_flow_error_equals_mean_disparity():
    from doduo.eval.stereo import load_motorcycle

    left, right, disp = load_motorcycle()
    res = evaluate_motorcycle(ZeroFlow(), (160, 240), (left, right, disp))
    valid = np.isfinite(disp) & (np.arange(disp.shape[1])[None] - np.nan_to_num(disp, posinf=0) >= -0.5)
    assert res["epe"] == pytest.approx(disp[valid].mean(), rel=1e-6)
    assert res["n_points"] == valid.sum()


def test_stress_truth_and_determinism():
    a = make_stress_set(96, ("astronaut",), 1, seed=3)
    b = make_stress_set(96, ("astronaut",), 1, seed=3)
    assert [p.kind for p in a] == ["homography", "nonrigid"]
    for p, q in zip(a, b):
        np.testing.assert_array_equal(p.target, q.target)
        assert np.all((p.truth >= 0) & (p.truth <= 95))
    # the target really is the warped source: sampling it at the truth reproduces the source (up to relighting)
    for p in a:
        s = p.source.mean(-1).astype(float)
        t = p.target.mean(-1).astype(float)
        sv = map_coordinates(s, [p.points[:, 1], p.points[:, 0]], order=1)
        tv = map_coordinates(t, [p.truth[:, 1], p.truth[:, 0]], order=1)
        assert np.corrcoef(sv, tv)[0, 1] > 0.9
    assert epe_scores(a[0].truth, a[0].truth)["delta_avg"] == 1.0


@needs_castle
def test_cli_flow_quick(tmp_path):
    out, md = tmp_path / "b.json", tmp_path / "b.md"
    assert main(["eval", "flow", "--methods", "zero", "dis", "--quick", "--json", str(out), "--markdown", str(md), "--quiet"]) == 0
    res = json.loads(out.read_text())["models"]
    assert set(res) == {"zero", "dis"}
    for key in ("castle", "motorcycle", "stress"):
        assert key in res["dis"]
    assert res["dis"]["castle"]["delta_avg"] > res["zero"]["castle"]["delta_avg"] + 0.2
    assert res["dis"]["motorcycle"]["epe"] < res["zero"]["motorcycle"]["epe"] / 3
    assert res["dis"]["stress"]["nonrigid"]["epe"] < res["zero"]["stress"]["nonrigid"]["epe"]
    text = md.read_text()
    assert "| dis |" in text and "AJ honest" in text and "Motorcycle EPE" in text


def test_cli_flow_append(tmp_path):
    out = tmp_path / "b.json"
    base = ["eval", "flow", "--quick", "--only", "motorcycle", "--json", str(out), "--quiet"]
    assert main(base + ["--methods", "zero"]) == 0
    assert main(base + ["--methods", "dis", "--append", "--markdown", str(tmp_path / "b.md")]) == 0
    res = json.loads(out.read_text())
    assert list(res["models"]) == ["zero", "dis"]
    assert "| zero |" in (tmp_path / "b.md").read_text()
    assert main(["eval", "flow", "--quick", "--only", "stress", "--json", str(out), "--quiet", "--methods", "zero", "--append"]) == 1


@needs_castle
def test_cli_castle_pickle_then_eval_tapvid(tmp_path):
    pkl, out = tmp_path / "castle.pkl", tmp_path / "c.json"
    assert main(["eval", "castle-pickle", str(pkl), "--points", "16", "--stride", "8"]) == 0
    assert main(["eval", "tapvid", "--data", str(pkl), "--model", "zero", "--json", str(out), "--quiet"]) == 0
    res = json.loads(out.read_text())
    assert list(res["per_video"]) == ["castle-simu"]
    assert res["mean"]["n_frames"] == 5 and res["mean"]["ad"] > 10  # the camera moves: zero flow is far off


def test_rotation_set_truth_follows_the_turn_and_zoom():
    import cv2

    from doduo.eval.stress import IMAGES, make_rotation_set, photo, rotation_pair

    src = photo("coffee", 128)
    target, pts, truth = rotation_pair(src, np.random.default_rng(0))
    inside = np.all((truth >= 1) & (truth <= 126), axis=1)
    grey_s, grey_t = (cv2.cvtColor(x, cv2.COLOR_RGB2GRAY).astype(np.float32) for x in (src, target))
    at_truth = cv2.remap(grey_t, truth[inside, 0].astype(np.float32)[None], truth[inside, 1].astype(np.float32)[None],
                         cv2.INTER_LINEAR)[0]
    assert np.median(np.abs(at_truth - grey_s[pts[inside, 1].astype(int), pts[inside, 0].astype(int)])) < 4  # grey levels
    d = np.linalg.norm(truth[1:] - truth[:-1], axis=1)  # neighbours 8 px apart: the zoom's share of 8 px
    assert 0.7 * 8 - 0.1 < np.median(d) < 1.4 * 8 + 0.1
    pairs = make_rotation_set(128, IMAGES[:2], per_image=2)
    fits = [np.linalg.lstsq(np.c_[p.points, np.ones(len(p.points))], p.truth, rcond=None)[0].T for p in pairs]  # [2, 3] each
    angles = [abs(np.degrees(np.arctan2(m[0, 1], m[0, 0]))) for m in fits]  # cv2.getRotationMatrix2D's convention
    zooms = [np.hypot(m[0, 0], m[0, 1]) for m in fits]
    assert len(pairs) == 4 and all(p.kind == "rotation" for p in pairs)
    assert all(25 - 1e-6 <= a <= 60 + 1e-6 for a in angles) and all(0.7 - 1e-6 <= z <= 1.4 + 1e-6 for z in zooms)


def test_flow_benchmarks_run_the_rotation_set(tmp_path):
    out = tmp_path / "r.json"
    assert main(["eval", "flow", "--quick", "--only", "rotation", "--methods", "zero", "dis", "--json", str(out), "--quiet"]) == 0
    res = json.loads(out.read_text())
    assert set(res["models"]) == {"zero", "dis"} and res["models"]["zero"]["rotation"]["n_pairs"] == 2
    assert res["models"]["zero"]["rotation"]["delta_avg"] < 0.2  # nothing stays put under a 25-60 degree turn
    assert "rotation" in res["record"]["data"]
