"""The TAP-Vid protocol and `doduo eval tapvid` on small pickles in the official format."""
import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
import skimage.data

from fakes import ReadAheadDIS

from doduo.interface import CorrespondenceModel
from doduo.results import MatchResult
from doduo.baselines.opencv_flow import DISFlow
from doduo.baselines.simple import ZeroFlow
from doduo.cli import main
from doduo.eval import runner
from doduo.eval.tapvid_protocol import ProtocolConfig, evaluate_video
from doduo.eval.tapvid import prepare_video

VEL = np.array([3.0, 2.0])  # px per frame at 128x128 (6, 4 px at 256x256)


def translating_video(t=6, size=128, n=24, seed=0):
    """A real photograph panned by VEL px per frame; truth is known exactly."""
    img = skimage.data.astronaut()[::2, ::2]  # 256 x 256
    frames = np.stack([img[40 - int(VEL[1] * k):40 - int(VEL[1] * k) + size, 40 - int(VEL[0] * k):40 - int(VEL[0] * k) + size]
                       for k in range(t)])
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(24, 80, (n, 2))
    tracks = p0[:, None] + np.arange(t)[None, :, None] * VEL  # doduo pixels at 128
    occ = np.zeros((n, t), bool)
    occ[:4, 3:] = True   # "occluded" after frame 3 (the content is actually still there)
    occ[4:8, :2] = True  # first visible at frame 2
    return {"video": frames, "points": (tracks + 0.5) / size, "occluded": occ}


def test_dis_recovers_translation_oracle_perfect():
    video = prepare_video("v", translating_video(), "first", (256, 256))
    assert set(np.round(video.query_points[:, 0]).astype(int)) == {0, 2}
    res = evaluate_video(DISFlow(), video, ProtocolConfig())
    assert res["delta_avg"] == 1.0 and res["aj_oracle"] == 1.0
    assert res["ad"] < 0.3
    # honest occlusion: the 'occluded' points are visible to the model, so OA < 1 and AJ honest < 1
    assert res["oa_honest"] < 1.0 and 0.6 < res["aj_honest"] < 1.0


def test_zero_flow_fails_and_pixel_convention():
    video = prepare_video("v", translating_video(), "first", (256, 256))
    res = evaluate_video(ZeroFlow(), video, ProtocolConfig(backward=False, fb_threshold=None))
    # zero flow predicts the query point: error = 2 * |VEL| * gap at 256
    gaps = [(f - np.round(q[0])) for q, o in zip(video.query_points, video.occluded) for f in range(6) if f > q[0] and not o[f]]
    expected = np.mean([2 * np.linalg.norm(VEL) * g for g in gaps])
    assert res["ad"] == pytest.approx(expected, rel=1e-6)
    assert res["delta_avg"] < 0.4


class _Recorder(CorrespondenceModel):
    """Oracle-free model that records which pairs are matched and returns the query points."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def match(self, src, dst, points):
        self.calls.append((int(np.asarray(src)[0, 0, 0]), int(np.asarray(dst)[0, 0, 0])))
        p = np.asarray(points, np.float32)
        import torch
        return MatchResult(torch.from_numpy(p), torch.ones(len(p)), torch.ones(len(p), dtype=torch.bool))


def test_each_frame_matched_directly_against_query_frame():
    e = translating_video(t=5)
    e["video"] = np.stack([np.full((128, 128, 3), k, np.uint8) for k in range(5)])  # frame id in pixel value
    e["occluded"][:] = False
    e["occluded"][:3, :2] = True  # three tracks queried at frame 2
    model = _Recorder()
    evaluate_video(model, prepare_video("v", e, "first"), ProtocolConfig(backward=True))
    forward = [c for c in model.calls if c[0] < c[1]]
    assert forward == [(0, 1), (0, 2), (0, 3), (0, 4), (2, 3), (2, 4)]  # no chaining, later frames only
    assert sorted(c for c in model.calls if c[0] > c[1]) == sorted((b, a) for a, b in forward)  # backward checks


def test_strided_mode_matches_all_other_frames():
    e = translating_video(t=6)
    e["occluded"][:] = False
    model = _Recorder()
    res = evaluate_video(model, prepare_video("v", e, "strided"), ProtocolConfig(query_mode="strided", backward=False))
    assert len(model.calls) == 2 * 5  # query frames 0 and 5, each against the 5 others
    assert res["n_queries"] == 48


def _write(tmp_path, videos):
    path = tmp_path / "tiny_tapvid.pkl"
    with open(path, "wb") as f:
        pickle.dump(videos, f)
    return path


def test_cli_tapvid_and_resume(tmp_path, monkeypatch):
    data = _write(tmp_path, {"pan-a": translating_video(seed=0), "pan-b": translating_video(seed=1), "pan-c": translating_video(seed=2)})
    out = tmp_path / "res.json"
    calls = []
    real = runner.evaluate_video

    def flaky(model, video, config, progress=False, **kw):
        calls.append(video.name)
        if video.name == "pan-c" and len(calls) == 3:
            raise KeyboardInterrupt  # simulate a killed run
        return real(model, video, config, progress, **kw)

    monkeypatch.setattr(runner, "evaluate_video", flaky)
    args = ["eval", "tapvid", "--data", str(data), "--model", "dis", "--json", str(out), "--quiet"]
    with pytest.raises(KeyboardInterrupt):
        main(args)
    partial = tmp_path / "res.partial.json"
    assert set(json.loads(partial.read_text())["items"]) == {"pan-a", "pan-b"}
    assert main(args) == 0
    assert calls == ["pan-a", "pan-b", "pan-c", "pan-c"]  # finished videos were not redone
    res = json.loads(out.read_text())
    assert list(res["per_video"]) == ["pan-a", "pan-b", "pan-c"]
    assert res["mean"]["delta_avg"] == 1.0 and res["mean"]["n_queries"] == 72
    assert not partial.exists()
    # the predictions of all three videos, the two from before the interruption included
    pred = runner.load_predictions(tmp_path / "res.tracks.npz")
    assert list(pred) == ["pan-a", "pan-b", "pan-c"]
    assert not (tmp_path / "res.tracks.npz.parts").exists()
    with np.load(tmp_path / "res.tracks.npz") as z:
        assert list(z["resolution"]) == [256, 256]


def test_saved_predictions_rescore_to_the_same_metrics(tmp_path):
    """The npz holds TAP-Vid-layout tracks/visibility that give the JSON's numbers with the official metric."""
    from doduo.eval.metrics import compute_tapvid_metrics

    entries = {"pan-a": translating_video(seed=0), "pan-b": translating_video(t=5, n=10, seed=3)}
    data = _write(tmp_path, entries)
    out, npz = tmp_path / "r.json", tmp_path / "preds" / "p.npz"
    assert main(["eval", "tapvid", "--data", str(data), "--model", "dis", "--json", str(out), "--predictions", str(npz),
                 "--quiet"]) == 0
    res, pred = json.loads(out.read_text()), runner.load_predictions(npz)
    assert list(pred) == ["pan-a", "pan-b"]
    for name, entry in entries.items():
        video, p = prepare_video(name, entry, "first", (256, 256)), pred[name]
        n, t = video.occluded.shape
        assert p["tracks"].shape == (n, t, 2) and p["visible"].shape == (n, t) and p["occluded"].dtype == bool
        np.testing.assert_array_equal(p["visible"], ~p["occluded"])
        np.testing.assert_array_equal(p["query_points"], video.query_points)
        qt = np.round(video.query_points[:, 0]).astype(int)
        assert p["visible"][np.arange(n), qt].all()  # the query frame is visible
        m = compute_tapvid_metrics(video.query_points[None], video.occluded[None], video.target_points[None],
                                   p["occluded"][None], p["tracks"][None], "first")
        assert float(m["average_jaccard"][0]) == res["per_video"][name]["aj_honest"]  # exactly: float64 tracks
        assert float(m["average_pts_within_thresh"][0]) == res["per_video"][name]["delta_avg"]
    assert main(["eval", "tapvid", "--data", str(data), "--model", "zero", "--json", str(tmp_path / "z.json"),
                 "--predictions", "none", "--quiet"]) == 0
    assert not (tmp_path / "z.tracks.npz").exists()


def test_cli_errors(tmp_path, capsys):
    assert main(["eval", "tapvid", "--data", str(tmp_path / "none.pkl"), "--model", "zero", "--json", str(tmp_path / "o.json")]) == 1
    assert "not found" in capsys.readouterr().err


def test_match_frames_with_read_ahead_gives_same_results():
    video = prepare_video("v", translating_video(t=5), "first", (128, 128))
    model = ReadAheadDIS()
    a = evaluate_video(model, video, ProtocolConfig())
    b = evaluate_video(DISFlow(), video, ProtocolConfig())
    assert model.batches > 0
    for k in ("aj_oracle", "aj_honest", "delta_avg", "ad", "oa_honest"):
        assert a[k] == pytest.approx(b[k], abs=1e-9), k


# ----------------------------------------------------------------- sharded / distributed runs
def _without_seconds(obj):
    """The results JSON less its wall times and its record (date, load, command: what differs between runs)."""
    if isinstance(obj, dict):
        return {k: _without_seconds(v) for k, v in obj.items() if k not in ("seconds", "record")}
    return obj


def _tiny_set(tmp_path, n=3):
    return _write(tmp_path, {f"pan-{k}": translating_video(t=4, n=8, seed=k) for k in range(n)})


def _cli_config():
    return ProtocolConfig(query_mode="first", fb_threshold=4.0, conf_threshold=None, backward=True)  # the CLI's defaults


def test_shards_cover_the_videos_and_merge_in_run_order():
    names = [f"v{k}" for k in range(7)]
    shards = [runner.shard_names(names, r, 3) for r in range(3)]
    assert sorted(sum(shards, [])) == sorted(names) and shards[0] == ["v0", "v3", "v6"]
    config = {"videos": names}
    parts = [runner.ShardResult(config, {n: {"x": float(i)} for i, n in enumerate(names) if n in s}, {}) for s in shards]
    res, _ = runner.merge_shards(parts[::-1])
    assert list(res["per_video"]) == names and res["mean"]["x"] == 3.0
    with pytest.raises(ValueError, match="in no shard"):
        runner.merge_shards(parts[:2])
    with pytest.raises(ValueError):
        runner.shard_names(names, 3, 3)


def test_world_from_env():
    from doduo.distributed import device_for, world_from_env

    assert not world_from_env({}).distributed
    w = world_from_env({"RANK": "3", "WORLD_SIZE": "4", "LOCAL_RANK": "1"})
    assert (w.rank, w.size, w.local_rank, w.distributed) == (3, 4, 1, True)
    assert device_for("cuda", w) == "cuda:1" and device_for("cpu", w) == "cpu"
    with pytest.raises(ValueError):
        world_from_env({"RANK": "2", "WORLD_SIZE": "2"})


def test_single_process_resumes_a_sharded_run(tmp_path, monkeypatch):
    """Finished videos of any rank's sidecar are reused, whatever the number of processes now."""
    data = _tiny_set(tmp_path)
    out = tmp_path / "r.json"
    runner.evaluate_shard(ZeroFlow(), data, _cli_config(), resume_path=tmp_path / "r.partial.rank0.json", progress=False,
                          model_name="zero", predictions_path=tmp_path / "r.tracks.npz", rank=0, world_size=2)
    calls = []
    real = runner.evaluate_video

    def counted(model, video, config, progress=False, **kw):
        calls.append(video.name)
        return real(model, video, config, progress, **kw)

    monkeypatch.setattr(runner, "evaluate_video", counted)
    assert main(["eval", "tapvid", "--data", str(data), "--model", "zero", "--json", str(out), "--quiet"]) == 0
    assert calls == ["pan-1"]  # rank 0 of 2 had done pan-0 and pan-2
    assert list(runner.load_predictions(tmp_path / "r.tracks.npz")) == ["pan-0", "pan-1", "pan-2"]
    assert not list(tmp_path.glob("r.partial*")) and not (tmp_path / "r.tracks.npz.parts").exists()
    assert main(["eval", "tapvid", "--data", str(data), "--model", "zero", "--json", str(tmp_path / "s.json"), "--quiet"]) == 0
    assert _without_seconds(json.loads(out.read_text())) == _without_seconds(json.loads((tmp_path / "s.json").read_text()))
    rec = json.loads(out.read_text())["record"]  # the CLI's report carries the common record
    assert rec["benchmark"] == "tapvid" and rec["methods"] == ["zero"] and rec["data"]["tiny_tapvid.pkl"]["sha256"]


def test_torchrun_two_processes_merge_equals_single_process(tmp_path):
    """`torchrun --nproc_per_node 2 -m doduo eval tapvid` (2 CPU processes, gloo): the same JSON and npz."""
    data = _tiny_set(tmp_path)
    args = ["eval", "tapvid", "--data", str(data), "--model", "zero", "--quiet", "--json"]
    assert main(args + [str(tmp_path / "single.json")]) == 0
    # a killed distributed run whose rank 1 had finished its video (pan-1): its sidecar and part are left
    runner.evaluate_shard(ZeroFlow(), data, _cli_config(), resume_path=tmp_path / "multi.partial.rank1.json", progress=False,
                          model_name="zero", predictions_path=tmp_path / "multi.tracks.npz", rank=1, world_size=2)
    side = tmp_path / "multi.partial.rank1.json"
    stored = json.loads(side.read_text())
    stored["items"]["pan-1"]["seconds"] = 12345.0  # marks the stored result: reused, not recomputed
    side.write_text(json.dumps(stored))
    launcher = ("RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT")  # not those of an outer launch
    env = {k: v for k, v in os.environ.items() if k not in launcher} | {"OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
                           "-m", "doduo", *args, str(tmp_path / "multi.json")],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "3 videos from 2 processes" in proc.stdout
    single, multi = (json.loads((tmp_path / f"{k}.json").read_text()) for k in ("single", "multi"))
    assert list(multi["per_video"]) == ["pan-0", "pan-1", "pan-2"]
    assert _without_seconds(multi) == _without_seconds(single)
    assert multi["per_video"]["pan-1"]["seconds"] == 12345.0
    a, b = runner.load_predictions(tmp_path / "single.tracks.npz"), runner.load_predictions(tmp_path / "multi.tracks.npz")
    assert list(a) == list(b)
    for name in a:
        assert a[name].keys() == b[name].keys()
        for key in a[name]:
            np.testing.assert_array_equal(a[name][key], b[name][key])
    assert not list(tmp_path.glob("multi.partial*")) and not (tmp_path / "multi.tracks.npz.parts").exists()
