"""Rendered RGB-D pairs -> articulation, benchmark runner, file I/O, drawing and the CLI."""
import json

import numpy as np
import pytest

from fakes import FixedFlowModel

from doduo.articulation import DEFAULT_THRESHOLD, articulation_from_flow, articulation_from_rgbd, joint_errors
from doduo.articulation.benchmark import format_tables, run_method, summarize
from doduo.articulation.depth_files import read_depth, read_mask, write_depth_png, write_sample
from doduo.articulation.rendered_pairs import make_samples, true_flow, visibility
from doduo.articulation.drawing import draw_joint
from doduo.cli import main


@pytest.fixture(scope="module")
def samples():
    return make_samples(3, seed=7, size=(96, 96))  # cabinet, laptop, drawer


def test_samples_have_exact_ground_truth(samples):
    kinds = [s.kind for s in samples]
    assert kinds == ["cabinet", "laptop", "drawer"]
    for s in samples:
        assert s.src_rgb.shape == (96, 96, 3) and s.src_depth.dtype == np.float32
        assert s.mask.mean() > 0.015 and visibility(s)[s.mask].mean() > 0.7
        assert not np.array_equal(s.src_rgb, s.dst_rgb)  # the part moved
        assert np.isclose(np.linalg.norm(s.joint.axis), 1.0) and s.joint.state > 0
    again = make_samples(3, seed=7, size=(96, 96))
    assert all(np.array_equal(a.src_rgb, b.src_rgb) and np.array_equal(a.dst_depth, b.dst_depth) for a, b in zip(samples, again))


@pytest.mark.parametrize("auto_mask", [False, True])
def test_true_flow_recovers_the_joint_through_rgbd_pipeline(samples, auto_mask):
    for s in samples:
        model = FixedFlowModel(true_flow(s))
        res = articulation_from_rgbd(model, s.src_rgb, s.src_depth, s.dst_rgb, s.dst_depth, s.intrinsics,
                                     mask=None if auto_mask else s.mask, joint="auto", stride=1)
        err = joint_errors(res.joint, s.joint)
        assert res.joint.type == s.joint.type, s.kind
        assert err["angle"] < 1.0, s.kind
        if s.joint.type == "revolute":
            assert err["pos"] < 0.02 and err["state"] < 1.0
        else:
            assert err["state"] < 0.005


def test_benchmark_rows_and_table(samples):
    rows = run_method(true_flow, samples, stride=2)
    summ = summarize(rows)
    assert summ["revolute"]["n"] == 2 and summ["prismatic"]["n"] == 1
    assert summ["revolute"]["angle"] < 1.0 and summ["revolute"]["dist"] < 0.05  # occlusion edges land elsewhere
    zero_rows = run_method(lambda s: np.zeros((2, 96, 96)), samples, stride=2)
    zero = summarize(zero_rows)
    assert zero["revolute"]["dist"] > 5 * summ["revolute"]["dist"]
    table = format_tables({"oracle": summ, "zero": zero, "missing": {"skipped": "not installed"}})
    assert "| oracle |" in table and "| zero |" in table and "missing" not in table
    assert "Angle (deg) | Pos (m) | State (deg) | Dist (m)" in table


def test_failed_fit_is_scored_as_static(samples):
    s = samples[0]
    flow = np.zeros((2, 96, 96))
    flow[0] = 500.0  # everything leaves the image: no valid target depth
    row = run_method(lambda _: flow, [s])[0]
    assert row["failed"] and row["angle"] == 90.0
    assert row["state"] == pytest.approx(np.degrees(s.joint.state))


def test_depth_and_mask_files_round_trip(tmp_path, samples):
    s = samples[0]
    write_depth_png(tmp_path / "d.png", s.src_depth)
    d = read_depth(tmp_path / "d.png")
    assert np.abs(d - s.src_depth).max() <= 0.0005 + 1e-9 and ((d > 0) == (s.src_depth > 0)).all()
    np.save(tmp_path / "d.npy", s.src_depth)
    np.testing.assert_allclose(read_depth(tmp_path / "d.npy"), s.src_depth, rtol=1e-6)
    info = write_sample(s, tmp_path / "sample")
    assert (read_mask(tmp_path / "sample" / "mask.png") == s.mask).all()
    assert info["joint"]["type"] == "revolute"
    with pytest.raises(FileNotFoundError):
        read_depth(tmp_path / "nope.png")


def test_draw_joint_marks_the_projected_axis(samples):
    s = samples[0]
    img = draw_joint(np.zeros((96, 96, 3), np.uint8), s.joint, s.intrinsics, gt=s.joint)
    red = (img[..., 0] > 150) & (img[..., 1] < 100)
    assert red.sum() > 20
    from doduo.camera import project

    px = np.rint(project(s.joint.pivot, s.intrinsics)).astype(int)
    if (0 <= px).all() and (px < 96).all():
        assert red[max(px[1] - 2, 0): px[1] + 3, max(px[0] - 2, 0): px[0] + 3].any()


def test_cli_estimate_writes_json_and_png(tmp_path, samples):
    s = samples[2]
    folder = tmp_path / "pair"
    write_sample(s, folder)
    # identical frames with the zero-flow model: nothing moves, the answer must be "static"
    rc = main(["articulation", "--src", str(folder / "src.png"), str(folder / "src_depth.png"),
               "--dst", str(folder / "src.png"), str(folder / "src_depth.png"), "--intrinsics", *map(str, s.intrinsics),
               "--mask", str(folder / "mask.png"), "--model", "zero", "-o", str(tmp_path / "out")])
    assert rc == 0
    out = json.loads((tmp_path / "out" / "articulation.json").read_text())
    assert out["type"] == "static" and out["num_inliers"] > 50 and np.isfinite(out["pivot"]).all()
    assert out["threshold_m"] == DEFAULT_THRESHOLD  # not given: the library's default, resolved at run time
    assert (tmp_path / "out" / "articulation.png").is_file()
    assert main(["articulation", "--src", str(folder / "src.png"), str(folder / "src_depth.png")]) == 1  # missing args


def test_flow_pipeline_rejects_bad_input(samples):
    s = samples[0]
    with pytest.raises(ValueError, match="sizes differ"):
        articulation_from_flow(np.zeros((2, 50, 50)), s.src_depth, s.dst_depth, s.intrinsics, mask=s.mask)
    with pytest.raises(ValueError, match="fewer than 3"):
        articulation_from_flow(np.zeros((2, 96, 96)), s.src_depth, s.dst_depth, s.intrinsics, mask=np.zeros((96, 96), bool))
