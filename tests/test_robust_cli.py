"""The command line under hostile input (issue 16): every failure is one line with exit code 1
(usage errors: 2), nothing outside ``-o`` changes, and outputs neither collide nor mislead."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from PIL import Image
from skimage import data

from doduo.cli import main
from doduo.eval.tapvid import write_tapvid_pickle
from doduo.track import load_points, output_paths
from test_robust_inputs import bomb_png


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` with its bytes (to prove nothing changed)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``doduo ARGV`` in this process: (exit code, stdout, stderr); argparse usage errors give 2."""
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_line_error(err: str, command: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"doduo {command}: error: "), err
    return lines[0]


@pytest.fixture()
def pair(tmp_path) -> tuple[Path, Path]:
    img = data.astronaut()[100:228, 100:260]
    Image.fromarray(img).save(tmp_path / "a.png")
    Image.fromarray(np.roll(img, 5, axis=1)).save(tmp_path / "b.png")
    return tmp_path / "a.png", tmp_path / "b.png"


def test_bomb_and_bad_images_fail_before_anything_is_written(tmp_path, pair, capsys):
    bomb_png(tmp_path / "bomb.png")
    before = snapshot(tmp_path)
    for bad in ("bomb.png", "missing.png"):
        rc, out, err = run_cli(["match", str(tmp_path / bad), str(pair[1]), "-o", str(tmp_path / "o"), "--model", "zero"],
                               capsys)
        line = one_line_error(err, "match")
        assert rc == 1 and out == "" and ("MAX_IMAGE_PIXELS" in line or "not found" in line)
    assert snapshot(tmp_path) == before and not (tmp_path / "o").exists()


def test_output_that_is_a_file_or_an_input_is_refused(tmp_path, pair, capsys):
    (tmp_path / "taken").write_text("keep me")
    before = snapshot(tmp_path)
    rc, _, err = run_cli(["match", str(pair[0]), str(pair[1]), "-o", str(tmp_path / "taken"), "--model", "zero"], capsys)
    assert rc == 1 and "not a folder" in one_line_error(err, "match")
    flow_png = tmp_path / "flow.png"  # an input named like an output, in the output folder
    Image.open(pair[0]).save(flow_png)
    before = snapshot(tmp_path)
    rc, _, err = run_cli(["match", str(flow_png), str(pair[1]), "-o", str(tmp_path), "--model", "zero"], capsys)
    assert rc == 1 and "is one of the inputs" in one_line_error(err, "match")
    assert snapshot(tmp_path) == before


def test_match_lists_only_the_files_it_wrote(tmp_path, pair, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    rc, stdout, _ = run_cli(["match", str(pair[0]), str(pair[1]), "-o", str(out), "--model", "zero", "--quiet"], capsys)
    assert rc == 0
    files = json.loads(stdout)["files"]
    assert files == sorted(["flow.npy", "flow.flo", "flow.png", "confidence.npy", "visible.npy", "warped.png", "matches.png",
                            "summary.json"])
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("argv", [
    ["view", "a.png", "b.png", "--port", "70000"],
    ["view", "a.png", "b.png", "--port", "-1"],
    ["match", "a.png", "b.png", "-o", "o", "--max-side", "0"],
    ["match", "a.png", "b.png", "-o", "o", "--max-pixels", "-5"],
    ["match", "a.png", "b.png", "-o", "o", "--points", "0"],
    ["eval", "tapvid", "--data", "x.pkl", "--json", "r.json", "--max-videos", "0"],
    ["track", "v.avi", "--grid", "0", "-o", "o"],
    ["track", "v.avi", "--grid", "2", "-o", "o", "--max-frames", "0"],
    ["track", "v.avi", "--grid", "2", "-o", "o", "--max-side", "-1"],
])
def test_bad_option_values_are_usage_errors(tmp_path, argv, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run_cli(argv, capsys)
    assert rc == 2 and "error: argument" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a torch build or machine without CUDA")
def test_unavailable_device_is_a_usage_error(pair, capsys):
    rc, _, err = run_cli(["match", str(pair[0]), str(pair[1]), "-o", "o", "--device", "cuda"], capsys)
    assert rc == 2 and "CUDA is not available" in err and "Traceback" not in err


@pytest.mark.parametrize("text, override, expect", [
    ("optim: [unclosed\n", [], "not valid YAML"),
    ("checkpoint_every: 0\n", [], "checkpoint_every must be >= 1"),
    ("log_every: 0\n", [], "log_every must be >= 1"),
    ("{}\n", ["optim.steps=0"], "optim.steps must be >= 1"),
    ("{}\n", ["seed.x=1"], "is not a config section"),
    ("{}\n", ["model.candidate_ratio=0"], "candidate_ratio must be in (0, 1]"),
])
def test_bad_training_configs_are_one_line(tmp_path, text, override, expect, capsys):
    (tmp_path / "c.yaml").write_text(text)
    rc, _, err = run_cli(["train", "run", str(tmp_path / "c.yaml"), f"out_dir={tmp_path / 'run'}", *override], capsys)
    assert rc == 1 and expect in one_line_error(err, "train run")
    assert not (tmp_path / "run").exists()


def test_models_into_a_closed_pipe_exits_quietly():
    r, w = os.pipe()
    os.close(r)  # the reader is gone before anything is written (as `doduo models | head -0`)
    proc = subprocess.run([sys.executable, "-m", "doduo", "models"], stdout=w, stderr=subprocess.PIPE, text=True,
                          timeout=120)
    os.close(w)
    assert proc.stderr == "" and proc.returncode == 1


@pytest.fixture(scope="module")
def video(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("vid")
    rng = np.random.default_rng(0)
    tex = cv2.GaussianBlur((rng.random((64, 96, 3)) * 255).astype(np.uint8), (5, 5), 1.5)
    vw = cv2.VideoWriter(str(root / "v.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 64))
    for i in range(4):
        vw.write(np.ascontiguousarray(tex[:, 2 * i:2 * i + 64]))
    vw.release()
    return root / "v.avi"


def test_track_outputs_keep_the_prefix_dots(tmp_path, video, capsys):
    assert output_paths("o/cam.1", ".npz")[0] != output_paths("o/cam.2", ".npz")[0]
    assert output_paths("o/run.npz", ".npz", ".csv") == (Path("o/run.npz"), Path("o/run.csv"))
    for cam in ("cam.1", "cam.2"):
        rc, _, _ = run_cli(["track", str(video), "--grid", "2", "-o", str(tmp_path / "o" / cam), "--model", "zero",
                            "--overlay", "none", "--quiet", "--no-backward"], capsys)
        assert rc == 0
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["cam.1.csv", "cam.1.npz", "cam.2.csv", "cam.2.npz"]


def test_track_never_overwrites_its_inputs(tmp_path, video, capsys):
    pts = tmp_path / "pts.csv"
    pts.write_text("x,y\n10,10\n20,30\n")
    before = snapshot(tmp_path)
    rc, _, err = run_cli(["track", str(video), "--points", str(pts), "-o", str(tmp_path / "pts"), "--model", "zero",
                          "--overlay", "none"], capsys)
    assert rc == 1 and "is one of the inputs" in one_line_error(err, "track")
    assert snapshot(tmp_path) == before


def test_points_file_bad_row_is_an_error_not_a_shift(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("x, y\n1, 2\n\n3, 4\n")
    np.testing.assert_array_equal(load_points(p), [[1, 2], [3, 4]])  # one header and blank lines are fine
    for body, line in (("x,y\n1,2\nabc,4\n5,6\n", 3), ("1,2\n3\n", 2), ("1,2,7\n", 1), ("1,2\nx,y\n", 2)):
        p.write_text(body)
        with pytest.raises(ValueError, match=f"line {line}: expected two numbers"):
            load_points(p)


def _tapvid_entry(t: int = 3, n: int = 4, occluded: bool = False) -> dict:
    rng = np.random.default_rng(0)
    return {"video": (rng.random((t, 32, 32, 3)) * 255).astype(np.uint8),
            "points": rng.uniform(0.2, 0.8, (n, t, 2)).astype(np.float32), "occluded": np.full((n, t), occluded)}


@pytest.mark.parametrize("videos, expect", [({}, "holds no videos"),
                                             ({"v": _tapvid_entry(occluded=True)}, "occluded in every frame")])
def test_eval_tapvid_on_nothing_to_score_says_so(tmp_path, videos, expect, capsys):
    write_tapvid_pickle(tmp_path / "d.pkl", videos)
    rc, out, err = run_cli(["eval", "tapvid", "--data", str(tmp_path / "d.pkl"), "--model", "zero", "--json",
                            str(tmp_path / "r.json"), "--quiet"], capsys)
    assert rc == 1 and expect in one_line_error(err, "eval tapvid") and out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.pkl"]


def test_view_port_in_use_or_bad_host_is_one_line_before_inference(pair, capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        rc, _, err = run_cli(["view", str(pair[0]), str(pair[1]), "--model", "zero", "--port", str(port)], capsys)
    assert rc == 1 and "choose another --port" in one_line_error(err, "view")  # no inference ran first
    rc, _, err = run_cli(["view", str(pair[0]), str(pair[1]), "--model", "zero", "--host", "no-such-host.invalid"], capsys)
    assert rc == 1 and "cannot listen on no-such-host.invalid" in one_line_error(err, "view")
