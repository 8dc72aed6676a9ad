"""`doduo match` / `doduo models` / `python -m doduo` end to end."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from PIL import Image
from skimage import data

from doduo.cli import main
from doduo.io import read_flo


def test_match_writes_all_outputs(tmp_path, official_ckpt, capsys):
    img = data.astronaut()[100:228, 100:260]
    Image.fromarray(img).save(tmp_path / "a.png")
    Image.fromarray(np.roll(img, 5, axis=1)).save(tmp_path / "b.jpg")
    out = tmp_path / "out"
    assert main(["match", str(tmp_path / "a.png"), str(tmp_path / "b.jpg"), "-o", str(out), "--model", str(official_ckpt)]) == 0
    captured = capsys.readouterr()
    assert "network at 160x128" in captured.err and "inference took" in captured.err  # status while it works
    assert json.loads(captured.out) == json.loads((out / "summary.json").read_text())  # stdout: the summary only
    summary = json.loads((out / "summary.json").read_text())
    assert summary["size"] == [128, 160]
    flow = np.load(out / "flow.npy")
    assert flow.shape == (2, 128, 160) and np.isfinite(flow).all()
    np.testing.assert_array_equal(read_flo(out / "flow.flo"), np.moveaxis(flow, 0, -1))
    for name in ("flow.png", "matches.png", "warped.png"):
        with Image.open(out / name) as im:
            assert im.size[1] == 128
    with Image.open(out / "matches.png") as im:
        assert im.size[0] == 320  # side by side


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    (tmp_path / "bad.png").write_bytes(b"nope")
    rc = main(["match", str(tmp_path / "bad.png"), str(tmp_path / "bad.png"), "-o", str(tmp_path / "o"), "--model", "zero"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err.startswith("doduo match: error: cannot decode image") and "\n" not in err


def test_models_listing_and_module_entry():
    res = subprocess.run([sys.executable, "-m", "doduo", "models"], capture_output=True, text=True, check=True)
    assert "dinov2-softargmax" in res.stdout and "doduo (default)" in res.stdout
    default = res.stdout.split("doduo (default)", 1)[1].split("\ndoduo-official", 1)[0]
    assert "refined by default: dis" in default and res.stdout.count("refined by default") == 1


def _pair_files(tmp_path):
    img = data.astronaut()[::4, ::4]  # [128, 128, 3]
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    Image.fromarray(img).save(a)
    Image.fromarray(np.roll(img, 3, axis=1)).save(b)
    return a, b


def test_an_interrupted_match_leaves_no_folder_that_looks_like_a_result(tmp_path, monkeypatch):
    """Files are staged and moved into -o only when all are written: a failure (or a kill) mid-way
    leaves no -o folder and no staging folder behind."""
    import doduo.pair_outputs as po

    a, b = _pair_files(tmp_path)

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(po, "draw_matches", broken)  # fails after the flow, confidence and visibility files and warped.png
    out = tmp_path / "out"
    assert main(["match", str(a), str(b), "-o", str(out), "--model", "zero"]) == 1
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]
    monkeypatch.undo()
    assert main(["match", str(a), str(b), "-o", str(out), "--model", "zero"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == summary["files"] and len(summary["files"]) == 8
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png", "out"]


def test_a_staging_folder_left_by_a_hard_kill_is_named_and_removed(tmp_path, capsys):
    """A kill that allowed no clean-up leaves ``.out.partial-*``: the next run into ``out`` says so and removes it."""
    a, b = _pair_files(tmp_path)
    stale = tmp_path / ".out.partial-abc123"
    stale.mkdir()
    (stale / "flow.npy").write_bytes(b"half")
    other = tmp_path / ".other.partial-x"  # another output's staging is not touched
    other.mkdir()
    assert main(["match", str(a), str(b), "-o", str(tmp_path / "out"), "--model", "zero"]) == 0
    assert "interrupted" in capsys.readouterr().err and ".out.partial-abc123" not in [p.name for p in tmp_path.iterdir()]
    assert other.is_dir() and (tmp_path / "out" / "summary.json").is_file()


def test_flow_png_carries_its_colour_key(tmp_path):
    from doduo.viz import flow_key

    a, b = _pair_files(tmp_path)
    assert main(["match", str(a), str(b), "-o", str(tmp_path / "o"), "--model", "zero"]) == 0
    with Image.open(tmp_path / "o" / "flow.png") as im:
        png = np.asarray(im.convert("RGB"))
    side = min(64, png.shape[0] // 3, png.shape[1] // 3)  # 42 for this 128x128 pair
    key = png[8:8 + side, -8 - side:-8].astype(int)
    np.testing.assert_array_equal(key, flow_key(side))
    c = side // 2
    r, g, bl = key[c, -2]  # the rim at +x: red (Middlebury wheel), the centre white
    assert r > 200 and g < 80 and bl < 80 and (key[c, c] > 240).all()
